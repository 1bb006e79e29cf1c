//! Range checks for the numeric config options of the image-based motion compensators: the
//! checks of [`rotrack_core::options`], re-exported where the `ecc`, `orb` and `sof` plugins have
//! always found them. The driver ([`crate::ImageCmc::new`]) turns a failed check into a
//! [`rotrack_core::Error::Config`].

pub use rotrack_core::options::{int_in, odd_in, Interval, Range, Rule};
