//! Frame-rate conversion with rotation-aware interpolation (SPEC 3.1).
//!
//! Output frame `k` sits at time `k / target_fps`, which falls between source frames
//! `i = floor(s)` and `i + 1` at `s = k * source_fps / target_fps`. Rotations are slerped and
//! translations lerped with weight `s - i`. When the ratio is an integer (120 -> 30, 60 -> 30)
//! every output time lands on a source frame and frames are taken as they are. The output
//! covers the source's span: frames up to the last source frame's time, none past it.

use crate::motion::{Motion, MotionError};
use crate::rotation::Quat;

/// Tolerance below which an output time counts as landing exactly on a source frame.
const ON_FRAME: f64 = 1e-9;

/// Resamples `motion` to `target_fps`. An empty clip stays empty.
pub fn resample(motion: &Motion, target_fps: f64) -> Result<Motion, MotionError> {
    if !(target_fps.is_finite() && target_fps > 0.0) {
        return Err(MotionError::BadFps(target_fps));
    }
    let src = motion.num_frames();
    if src == 0 || (target_fps - motion.fps()).abs() < 1e-12 {
        return Ok(motion.clone());
    }
    let ratio = motion.fps() / target_fps;
    let last = (src - 1) as f64;
    let out_frames = ((last / ratio) + ON_FRAME).floor() as usize + 1;
    let n = motion.skeleton().len();
    let has_t = motion.translations(0).is_some();
    let mut rotations: Vec<Quat> = Vec::with_capacity(out_frames * n);
    let mut roots = Vec::with_capacity(out_frames);
    let mut translations = has_t.then(|| Vec::with_capacity(out_frames * n));
    for k in 0..out_frames {
        let s = (k as f64 * ratio).min(last);
        let (i, w) = if (s - s.round()).abs() < ON_FRAME {
            (s.round() as usize, 0.0)
        } else {
            (s.floor() as usize, s - s.floor())
        };
        let j = (i + 1).min(src - 1);
        if w == 0.0 {
            rotations.extend_from_slice(motion.rotations(i));
            roots.push(motion.root(i));
        } else {
            let (a, b) = (motion.rotations(i), motion.rotations(j));
            rotations.extend(a.iter().zip(b).map(|(p, q)| p.slerp(*q, w)));
            roots.push(motion.root(i).lerp(motion.root(j), w));
        }
        if let (Some(t), Some(ta), Some(tb)) = (
            translations.as_mut(),
            motion.translations(i),
            motion.translations(j),
        ) {
            t.extend(ta.iter().zip(tb).map(|(p, q)| p.lerp(*q, w)));
        }
    }
    Motion::with_translations(
        motion.skeleton().clone(),
        target_fps,
        rotations,
        roots,
        translations,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::Vec3;
    use crate::skeleton::Skeleton;

    /// A clip whose every joint turns about Y at `speed` rad/s and whose root moves along X at
    /// 1 m/s: exact values are known at any time.
    fn spinning(fps: f64, frames: usize, speed: f64) -> Motion {
        let s = Skeleton::mixamo();
        let n = s.len();
        let mut rots = Vec::new();
        let mut roots = Vec::new();
        for f in 0..frames {
            let t = f as f64 / fps;
            rots.extend(std::iter::repeat_n(
                Quat::from_axis_angle(Vec3::Y, speed * t),
                n,
            ));
            roots.push(Vec3::new(t, 1.0, 0.0));
        }
        Motion::new(s, fps, rots, roots).unwrap()
    }

    fn check_exact(out: &Motion, speed: f64) {
        for k in 0..out.num_frames() {
            let t = k as f64 / out.fps();
            let want = Quat::from_axis_angle(Vec3::Y, speed * t);
            assert!(out.rotations(k)[5].angle_to(want) < 1e-9, "frame {k}");
            assert!((out.root(k).x - t).abs() < 1e-9, "frame {k}");
        }
    }

    #[test]
    fn integer_ratios_take_every_nth_frame() {
        for src in [120.0, 60.0] {
            let m = spinning(src, 241, 2.0);
            let out = resample(&m, 30.0).unwrap();
            let step = (src / 30.0) as usize;
            assert_eq!(out.num_frames(), 240 / step + 1);
            for k in 0..out.num_frames() {
                assert_eq!(out.rotations(k), m.rotations(k * step));
                assert_eq!(out.root(k), m.root(k * step));
            }
        }
    }

    #[test]
    fn upsampling_25_to_30_slerps_between_frames() {
        let m = spinning(25.0, 51, 3.0);
        let out = resample(&m, 30.0).unwrap();
        // 50 source intervals = 2 s -> 60 intervals at 30 fps.
        assert_eq!(out.num_frames(), 61);
        check_exact(&out, 3.0);
    }

    #[test]
    fn non_integer_downsampling_stays_on_the_true_curve() {
        let m = spinning(120.0, 100, 1.5);
        let out = resample(&m, 50.0).unwrap();
        check_exact(&out, 1.5);
        assert_eq!(out.num_frames(), (99.0 / 2.4f64).floor() as usize + 1);
    }

    #[test]
    fn same_rate_and_bad_rates() {
        let m = spinning(30.0, 5, 1.0);
        assert_eq!(resample(&m, 30.0).unwrap(), m);
        assert!(resample(&m, 0.0).is_err());
        assert!(resample(&m, f64::NAN).is_err());
    }
}
