//! Foot contact labels from ground-truth world positions (SPEC 2).
//!
//! A side is in contact at frame `t` when both of its toe joints (`ToeBase` and `Toe_End`)
//! move at most 0.01 m since the previous frame **and** are below 0.05 m. The first frame
//! uses the motion to the second frame.

use crate::rotation::Vec3;
use crate::skeleton::{Side, Skeleton};

/// Speed threshold in metres per frame (at 30 fps).
pub const CONTACT_SPEED: f64 = 0.01;
/// Height threshold in metres.
pub const CONTACT_HEIGHT: f64 = 0.05;

/// `[left, right]` contact labels (0 or 1) per frame from world positions `[frames][joints]`.
pub fn foot_contacts(skeleton: &Skeleton, positions: &[Vec<Vec3>]) -> Vec<[f32; 2]> {
    let sides = [skeleton.toes(Side::Left), skeleton.toes(Side::Right)];
    let n = positions.len();
    (0..n)
        .map(|t| {
            let (a, b) = if t == 0 {
                (0, 1.min(n - 1))
            } else {
                (t - 1, t)
            };
            sides.clone().map(|toes| {
                let on = !toes.is_empty()
                    && toes.iter().all(|&j| {
                        let speed = (positions[b][j] - positions[a][j]).norm();
                        speed <= CONTACT_SPEED && positions[t][j].y < CONTACT_HEIGHT
                    });
                f32::from(u8::from(on))
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::Motion;

    #[test]
    fn standing_is_contact_and_lifting_or_sliding_is_not() {
        let rig = Skeleton::mixamo();
        let rest = Motion::rest(rig.clone(), 30.0, 3)
            .unwrap()
            .world_positions();
        assert_eq!(foot_contacts(&rig, &rest), vec![[1.0, 1.0]; 3]);
        // Lift the whole body 10 cm: no contact.
        let lifted: Vec<Vec<Vec3>> = rest
            .iter()
            .map(|f| f.iter().map(|p| *p + Vec3::Y * 0.1).collect())
            .collect();
        assert_eq!(foot_contacts(&rig, &lifted), vec![[0.0, 0.0]; 3]);
        // Slide the body 2 cm per frame along X: speed above threshold.
        let sliding: Vec<Vec<Vec3>> = rest
            .iter()
            .enumerate()
            .map(|(t, f)| f.iter().map(|p| *p + Vec3::X * (0.02 * t as f64)).collect())
            .collect();
        assert_eq!(foot_contacts(&rig, &sliding), vec![[0.0, 0.0]; 3]);
        // Lift only the left toes at frame 2.
        let mut one = rest.clone();
        for j in rig.toes(Side::Left) {
            one[2][j].y += 0.2;
        }
        assert_eq!(foot_contacts(&rig, &one)[2], [0.0, 1.0]);
    }
}
