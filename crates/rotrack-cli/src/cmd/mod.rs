//! One module per subcommand.

#[cfg(feature = "ablation")]
pub mod ablate;
#[cfg(feature = "ablation")]
pub mod calibrate;
pub mod check;
pub mod convert;
pub mod demo;
pub mod draw;
pub mod eval;
pub mod inspect;
pub mod list;
pub mod models;
#[cfg(feature = "ros2")]
pub mod ros2;
pub mod run;
pub mod sim;

use rotrack::io::recording::SourceOptions;

/// Topic choices for recordings (MCAP, ROS 1 bag), over a config's `[source]` table.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct TopicArgs {
    /// The colour image topic of a recording.
    #[arg(long, value_name = "TOPIC")]
    pub color_topic: Option<String>,
    /// The depth image topic of a recording.
    #[arg(long, value_name = "TOPIC")]
    pub depth_topic: Option<String>,
    /// The IMU topic (gyro and accelerometer in one) of a recording.
    #[arg(long, value_name = "TOPIC")]
    pub imu_topic: Option<String>,
    /// The gyro topic, when gyro and accelerometer are separate streams.
    #[arg(long, value_name = "TOPIC")]
    pub gyro_topic: Option<String>,
    /// The accelerometer topic, when separate.
    #[arg(long, value_name = "TOPIC")]
    pub accel_topic: Option<String>,
}

impl TopicArgs {
    /// `o` with the flags given here replacing its topics.
    pub fn apply(&self, mut o: SourceOptions) -> SourceOptions {
        let set = |slot: &mut Option<String>, v: &Option<String>| {
            if v.is_some() {
                *slot = v.clone();
            }
        };
        set(&mut o.color, &self.color_topic);
        set(&mut o.depth, &self.depth_topic);
        set(&mut o.imu, &self.imu_topic);
        set(&mut o.gyro, &self.gyro_topic);
        set(&mut o.accel, &self.accel_topic);
        o
    }
}

/// The chunk compression a `--compression` value names (clap has checked it).
pub fn chunk_compression(name: &str) -> rotrack::io::recording::ChunkCompression {
    use rotrack::io::recording::ChunkCompression;
    match name {
        "none" => ChunkCompression::None,
        "zstd" => ChunkCompression::Zstd,
        _ => ChunkCompression::Lz4,
    }
}
