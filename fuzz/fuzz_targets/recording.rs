//! Recordings: the bytes as an MCAP or a ROS 1 bag (the first byte picks which), opened, indexed
//! for the RealSense topics and read through, as `rotrack run` and `rotrack inspect` do, and
//! every message visited. Seeds: any `.mcap` / `.bag` with a leading byte (0: MCAP, 1: bag).
#![no_main]

use libfuzzer_sys::fuzz_target;
use rotrack_io::recording::{
    index_recording, open_container, topic_stats, Container, SourceOptions,
};

fuzz_target!(|data: &[u8]| {
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    let ext = if which % 2 == 0 { "mcap" } else { "bag" };
    let path = std::env::temp_dir().join(format!("rotrack-fuzz-{}.{ext}", std::process::id()));
    if std::fs::write(&path, rest).is_err() {
        return;
    }
    if let Ok(c) = open_container(&path) {
        let _ = topic_stats(c.as_ref());
        let _ = index_recording(c.as_ref(), &SourceOptions::default());
        let _ = c.for_each(&|_| true, &mut |_| Ok(true));
    }
    let _ = std::fs::remove_file(&path);
});
