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
#[cfg(feature = "ablation")]
pub mod tune;

use rotrack::io::recording::SourceOptions;

/// Source choices over a config's `[source]` table: topics of recordings (MCAP, ROS 1 bag) and
/// the frame rate of a plain image folder.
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
    /// Frames per second of a plain folder of images, which has no times of its own [default:
    /// the config's `[source] frame_rate`, else 30]. Videos and recordings keep their own times;
    /// for `run` it is also the rate the tracker assumes on any sequence (the reference outputs
    /// use 30).
    #[arg(long, value_name = "FPS", value_parser = parse_frame_rate)]
    pub frame_rate: Option<f64>,
}

fn parse_frame_rate(s: &str) -> Result<f64, String> {
    let r: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if r.is_finite() && r > 0.0 && r <= 1000.0 {
        Ok(r)
    } else {
        Err(format!("{s}: needs 0 < frames per second <= 1000"))
    }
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
        if self.frame_rate.is_some() {
            o.frame_rate = self.frame_rate;
        }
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
