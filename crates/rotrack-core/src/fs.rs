//! The file-system rules every command shares:
//! - [`read`]: bounded reads of input files (regular files only, under a stated size limit);
//! - [`clash`]: whether two paths name the same file, and the check that no output of a command
//!   overwrites one of its inputs.

pub mod clash;
pub mod read;

pub use clash::{check_outputs, files_under, same_file, ClashError, RolePath};
pub use read::{
    open_limited, open_regular, read_bytes_limited, read_text_limited, Limited, MAX_CONFIG_BYTES,
    MAX_DESCRIPTION_BYTES, MAX_TABLE_BYTES,
};
