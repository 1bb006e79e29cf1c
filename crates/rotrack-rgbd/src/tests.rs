//! Tests of the whole folder format: reading back what the writer wrote.

use super::*;
use crate::fixtures::{scratch, small_camera, write_seq};
use rotrack_core::Affine2;
use rotrack_source::FrameSource;

#[test]
fn writes_and_streams_back_a_sequence() {
    let dir = scratch("roundtrip");
    let samples = write_seq(&dir);
    assert!(is_rgbd_sequence(&dir));
    let mut seq = RgbdSequence::open(&dir).unwrap();
    assert_eq!(seq.info().seq_length, 4);
    assert_eq!(seq.camera(), &small_camera());
    let mut prev_tau = None;
    let mut n = 0;
    while let Some(f) = seq.next_frame(true) {
        let f = f.unwrap();
        n += 1;
        assert_eq!(f.index, n);
        assert_eq!(f.timestamp, 0.1 * (n - 1) as f64);
        let c = f.color.as_ref().unwrap();
        assert_eq!(c.data[5], (5u8).wrapping_mul(n as u8));
        let d = f.depth.as_ref().unwrap();
        assert_eq!(d.data[3], 30 + n as u16);
        assert_eq!(f.intrinsics.unwrap().fy, 52.0);
        let tau = f.timestamp + 0.004;
        assert_eq!(f.imu_extrinsics.unwrap().time_offset_s, 0.004);
        // Brackets: first sample at or before the previous τ, last at or after this τ.
        let imu = &f.imu;
        assert!(!imu.is_empty());
        assert!(imu.last().unwrap().t >= tau, "frame {n}: {imu:?}");
        assert!(imu.len() < 2 || imu[imu.len() - 2].t < tau);
        match prev_tau {
            Some(p) => {
                assert!(imu[0].t <= p && imu[1].t > p, "frame {n}: {imu:?}");
            }
            None => assert_eq!(imu[0], samples[0]),
        }
        // Values survive the text round trip exactly.
        for s in imu.iter() {
            assert!(samples.contains(s));
        }
        prev_tau = Some(tau);
    }
    assert_eq!(n, 4);
    assert_eq!(read_points(&dir.join("gt/points.csv")).unwrap().len(), 4);
    let warps = read_warps(&dir.join("gt/warps.txt")).unwrap();
    assert_eq!(warps[2], Affine2::translation(3.0, 0.0));
    assert_eq!(
        read_rotations(&dir.join("gt/rotation.csv")).unwrap().len(),
        4
    );
    assert_eq!(read_imu(&dir.join(IMU_FILE)).unwrap(), samples);
    assert_eq!(
        read_times(&dir.join(TIMES_FILE)).unwrap()[3],
        (4, 0.30000000000000004)
    );
    let det = rotrack_mot::rows::read_detections(&dir.join("det/det.txt"), Some(4)).unwrap();
    assert_eq!(det[3][0].score, 0.9);
    let _ = std::fs::remove_dir_all(&dir);
}
