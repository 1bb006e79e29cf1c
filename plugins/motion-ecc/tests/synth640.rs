//! Accuracy on SYNTH-640 against its true warps, bound by the OpenCV-based reference of
//! `testdata/README.md` (ECC euclidean with correct rescaling, roboflow trackers on OpenCV 5.1, downscale 2: mean 0.40 px).

use rotrack_testkit::eval;

use eval::{summary, WarpSequence};
use rotrack_motion_ecc::{EccCompensator, EccConfig};
use rotrack_testkit::shared_or_skip;

#[test]
fn ecc_error_on_synth640_is_within_the_opencv_reference() -> anyhow::Result<()> {
    let Some(shared) = shared_or_skip("ecc accuracy on SYNTH-640") else {
        return Ok(());
    };
    let seq = WarpSequence::load(&shared.join("testdata/synth/SYNTH-640"))?;
    let mut comp = EccCompensator::new(EccConfig::default())?;
    let errors = seq.errors(&mut comp)?;
    let (mean, median, max) = summary(&errors);
    eprintln!("ecc on SYNTH-640 (downscale 2): error px mean {mean:.3} / median {median:.3} / max {max:.3}, {} failures", rotrack_core::MotionCompensator::failures(&comp));
    assert_eq!(errors.len(), 59);
    assert!(
        mean <= 0.40,
        "mean error {mean:.3} px above the OpenCV reference 0.40 px"
    );
    Ok(())
}
