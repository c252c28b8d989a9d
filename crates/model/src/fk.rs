//! Differentiable forward kinematics on the backend (SPEC 4.5) and the 6D rotation decoder.
//!
//! In: motion features `[batch, frames, 395]` (rot6d of every joint at `6j..6j+6`, root
//! translation at `390..393`, SPEC 2), or the rot6d and root parts separately. Out: world
//! joint positions `[batch, frames, joints, 3]` in metres.
//!
//! Semantics match the CPU FK of `dyad_data::fk`: `world_rot[root] = local[root]`,
//! `world_pos[root] = root_translation` (it replaces the root's offset); for a child j,
//! `world_rot[j] = world_rot[parent] * local[j]` and
//! `world_pos[j] = world_pos[parent] + world_rot[parent] * offset[j]`, rotations acting on
//! column vectors. 6D is the first two rows of the rotation matrix, decoded by Gram-Schmidt
//! on the rows (Zhou et al. 2019, "On the Continuity of Rotation Representations", sec. 4,
//! written for rows). Joints are processed one tree depth at a time (13 batched steps for the
//! 65-joint rig instead of 65), so the autodiff graph stays small.

use burn::tensor::{Device, Int, Tensor, TensorData};

use dyad_data::skeleton::Skeleton;

use crate::error::{ModelError, check_shape, ensure};

/// Added under the square root of vector norms so that the gradient stays finite at 0.
const NORM_EPS: f32 = 1e-12;

/// Joints of one tree depth, where their parents sit in the previous depth, and their offsets.
#[derive(Debug, Clone)]
struct Level {
    joints: Vec<i64>,
    parent_slots: Vec<i64>,
    offsets: Vec<f32>,
}

/// The FK layer of one skeleton.
#[derive(Debug, Clone)]
pub struct ForwardKinematics {
    joints: usize,
    root: usize,
    levels: Vec<Level>,
    /// For each joint, its slot in the processing order (to restore the joint order).
    slot_of_joint: Vec<i64>,
}

impl ForwardKinematics {
    /// Builds the layer from parents (exactly one root) and rest offsets in metres.
    pub fn new(parents: &[Option<usize>], offsets: &[[f64; 3]]) -> Result<Self, ModelError> {
        let n = parents.len();
        ensure(n > 0, "skeleton.joints", n, "needs at least one joint")?;
        ensure(
            offsets.len() == n,
            "skeleton.offsets",
            offsets.len(),
            &format!("needs one offset per joint ({n})"),
        )?;
        let roots: Vec<usize> = (0..n).filter(|&j| parents[j].is_none()).collect();
        ensure(
            roots.len() == 1,
            "skeleton.parents",
            format!("{roots:?}"),
            "needs exactly one root",
        )?;
        let mut depth = vec![usize::MAX; n];
        depth[roots[0]] = 0;
        // Resolve depths; a parent cycle or a parent out of range leaves a joint unresolved.
        for _ in 0..n {
            for j in 0..n {
                if let Some(p) = parents[j]
                    && p < n
                    && depth[p] != usize::MAX
                {
                    depth[j] = depth[p] + 1;
                }
            }
        }
        let unresolved: Vec<usize> = (0..n).filter(|&j| depth[j] == usize::MAX).collect();
        ensure(
            unresolved.is_empty(),
            "skeleton.parents",
            format!("{unresolved:?}"),
            "these joints do not reach the root",
        )?;
        let max_depth = depth.iter().copied().max().unwrap_or(0);
        // A joint's slot: its position within its own depth (parents are one depth up), and
        // its position in the concatenation of all depths (to restore the joint order).
        let mut slot_in_level = vec![0i64; n];
        let mut slot_of_joint = vec![0i64; n];
        let mut levels = Vec::with_capacity(max_depth + 1);
        let mut next_slot = 0i64;
        for level in 0..=max_depth {
            let joints: Vec<usize> = (0..n).filter(|&j| depth[j] == level).collect();
            for (i, &j) in joints.iter().enumerate() {
                slot_in_level[j] = i as i64;
                slot_of_joint[j] = next_slot;
                next_slot += 1;
            }
            let parent_slots = joints
                .iter()
                .map(|&j| parents[j].map_or(0, |p| slot_in_level[p]))
                .collect();
            let offsets = joints
                .iter()
                .flat_map(|&j| offsets[j].map(|v| v as f32))
                .collect();
            levels.push(Level {
                joints: joints.iter().map(|&j| j as i64).collect(),
                parent_slots,
                offsets,
            });
        }
        Ok(Self {
            joints: n,
            root: roots[0],
            levels,
            slot_of_joint,
        })
    }

    /// The layer of a [`Skeleton`] (e.g. `Skeleton::mixamo()`), with its rest offsets.
    pub fn from_skeleton(skeleton: &Skeleton) -> Result<Self, ModelError> {
        let parents: Vec<Option<usize>> = (0..skeleton.len()).map(|j| skeleton.parent(j)).collect();
        let offsets: Vec<[f64; 3]> = (0..skeleton.len())
            .map(|j| {
                let o = skeleton.offset(j);
                [o.x, o.y, o.z]
            })
            .collect();
        Self::new(&parents, &offsets)
    }

    /// Number of joints.
    pub fn joints(&self) -> usize {
        self.joints
    }

    /// World joint positions from motion features (rot6d of every joint, then root x/y/z;
    /// any further columns, the foot contacts, are ignored).
    ///
    /// # Shapes
    /// - motion: `[batch, frames, >= 6 * joints + 3]`
    /// - output: `[batch, frames, joints, 3]`
    pub fn forward(&self, motion: Tensor<3>) -> Result<Tensor<4>, ModelError> {
        let [b, t, d] = motion.dims();
        let need = 6 * self.joints + 3;
        if d < need {
            return Err(ModelError::Shape {
                name: "motion",
                actual: vec![b, t, d],
                expected: format!("[batch, frames, >= {need}]"),
            });
        }
        let rot6d = motion.clone().narrow(2, 0, 6 * self.joints);
        let root = motion.narrow(2, 6 * self.joints, 3);
        self.forward_parts(rot6d, root)
    }

    /// World joint positions from the rot6d block and the root translation.
    ///
    /// # Shapes
    /// - rot6d: `[batch, frames, 6 * joints]`
    /// - root: `[batch, frames, 3]`
    /// - output: `[batch, frames, joints, 3]`
    pub fn forward_parts(
        &self,
        rot6d: Tensor<3>,
        root: Tensor<3>,
    ) -> Result<Tensor<4>, ModelError> {
        let [b, t, _] = rot6d.dims();
        let j = self.joints;
        check_shape("rot6d", &rot6d.dims(), &[Some(b), Some(t), Some(6 * j)])?;
        check_shape("root", &root.dims(), &[Some(b), Some(t), Some(3)])?;
        let n = b * t;
        let device = rot6d.device();
        let local = rot6d_to_matrix(rot6d.reshape([n, j, 6]));
        let ints = |v: &[i64]| {
            Tensor::<1, Int>::from_data(TensorData::new(v.to_vec(), [v.len()]), &device)
        };

        // World rotations and positions of the previous depth; positions of all depths.
        let mut world_rot = local.clone().narrow(1, self.root, 1);
        let mut world_pos = root.reshape([n, 1, 3]);
        let mut positions = vec![world_pos.clone()];
        for level in &self.levels[1..] {
            let k = level.joints.len();
            let parents = ints(&level.parent_slots);
            let parent_rot = world_rot.select(1, parents.clone());
            let parent_pos = world_pos.select(1, parents);
            let local_rot = local.clone().select(1, ints(&level.joints));
            let offsets = offsets_tensor(&level.offsets, k, &device);
            let rotated = (parent_rot.clone() * offsets).sum_dim(3).reshape([n, k, 3]);
            world_rot = matmul3(parent_rot, local_rot);
            world_pos = parent_pos + rotated;
            positions.push(world_pos.clone());
        }
        let positions = Tensor::cat(positions, 1);
        Ok(positions
            .select(1, ints(&self.slot_of_joint))
            .reshape([b, t, j, 3]))
    }
}

/// Offsets `[1, k, 1, 3]`, broadcast against rotations `[n, k, 3, 3]` so that summing the
/// last axis gives `R * offset`.
fn offsets_tensor(offsets: &[f32], k: usize, device: &Device) -> Tensor<4> {
    Tensor::from_data(TensorData::new(offsets.to_vec(), [1, k, 1, 3]), device)
}

/// `A * B` for stacks of 3x3 matrices, by broadcasting (`C[i,k] = sum_j A[i,j] B[j,k]`);
/// cheaper than a batched gemm of tiny matrices.
///
/// # Shapes
/// - a, b, output: `[n, k, 3, 3]`
pub fn matmul3(a: Tensor<4>, b: Tensor<4>) -> Tensor<4> {
    let [n, k, _, _] = a.dims();
    (a.unsqueeze_dim::<5>(4) * b.unsqueeze_dim::<5>(2))
        .sum_dim(3)
        .reshape([n, k, 3, 3])
}

fn normalize(v: Tensor<3>) -> Tensor<3> {
    let norm = v.clone().square().sum_dim(2).add_scalar(NORM_EPS).sqrt();
    v / norm
}

/// Decodes 6D rotations (first two rows) into rotation matrices by Gram-Schmidt on the rows:
/// `r0 = normalize(a)`, `r1 = normalize(b - (r0 . b) r0)`, `r2 = r0 x r1`, `R = [r0; r1; r2]`.
///
/// # Shapes
/// - rot6d: `[n, joints, 6]`
/// - output: `[n, joints, 3, 3]` (row i of each matrix is `r_i`)
pub fn rot6d_to_matrix(rot6d: Tensor<3>) -> Tensor<4> {
    let a = rot6d.clone().narrow(2, 0, 3);
    let b = rot6d.narrow(2, 3, 3);
    let r0 = normalize(a);
    let along = (r0.clone() * b.clone()).sum_dim(2);
    let r1 = normalize(b - r0.clone() * along);
    let c = |v: &Tensor<3>, i: usize| v.clone().narrow(2, i, 1);
    let r2 = Tensor::cat(
        vec![
            c(&r0, 1) * c(&r1, 2) - c(&r0, 2) * c(&r1, 1),
            c(&r0, 2) * c(&r1, 0) - c(&r0, 0) * c(&r1, 2),
            c(&r0, 0) * c(&r1, 1) - c(&r0, 1) * c(&r1, 0),
        ],
        2,
    );
    Tensor::stack(vec![r0, r1, r2], 2)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flex() -> Device {
        Device::flex()
    }

    /// A 4-joint test tree: 0 root, 1 and 3 children of 0, 2 child of 1.
    fn tree() -> ForwardKinematics {
        let parents = [None, Some(0), Some(1), Some(0)];
        let offsets = [
            [9.0, 9.0, 9.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 2.0],
            [1.0, 0.0, 0.0],
        ];
        ForwardKinematics::new(&parents, &offsets).unwrap()
    }

    fn identity6d(j: usize) -> Vec<f32> {
        [1.0f32, 0.0, 0.0, 0.0, 1.0, 0.0].repeat(j)
    }

    #[test]
    fn rest_pose_is_the_offsets_summed_with_the_root_replaced_by_the_translation() {
        let fk = tree();
        let rot = Tensor::<3>::from_data(TensorData::new(identity6d(4), [1, 1, 24]), &flex());
        let root =
            Tensor::<3>::from_data(TensorData::new(vec![0.5f32, 1.0, -1.0], [1, 1, 3]), &flex());
        let p: Vec<f32> = fk
            .forward_parts(rot, root)
            .unwrap()
            .into_data()
            .try_to_vec()
            .unwrap();
        let want = [
            0.5, 1.0, -1.0, 0.5, 2.0, -1.0, 0.5, 2.0, 1.0, 1.5, 1.0, -1.0,
        ];
        assert_eq!(p, want);
    }

    #[test]
    fn hand_computed_rotations() {
        // Joint 1 rotated 90 degrees about +X (rows [1,0,0], [0,0,-1], [0,1,0]): its child's
        // offset (0, 0, 2) maps to (0, -2, 0). Root rotated 90 degrees about +Y (rows
        // [0,0,1], [0,1,0], [-1,0,0]) turns every offset: (0,1,0) -> (0,1,0), (1,0,0) ->
        // (0,0,-1), and the child of 1 ends at R_y R_x (0,0,2) = R_y (0,-2,0) = (0,-2,0).
        let fk = tree();
        let mut rot = identity6d(4);
        rot[..6].copy_from_slice(&[0.0, 0.0, 1.0, 0.0, 1.0, 0.0]);
        rot[6..12].copy_from_slice(&[1.0, 0.0, 0.0, 0.0, 0.0, -1.0]);
        let rot = Tensor::<3>::from_data(TensorData::new(rot, [1, 1, 24]), &flex());
        let root = Tensor::<3>::zeros([1, 1, 3], &flex());
        let p: Vec<f32> = fk
            .forward_parts(rot, root)
            .unwrap()
            .into_data()
            .try_to_vec()
            .unwrap();
        let want = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0];
        for (g, w) in p.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{p:?}");
        }
    }

    #[test]
    fn gram_schmidt_orthonormalises_unnormalised_input() {
        // a = (2, 0, 0), b = (1, 3, 0): r0 = x, r1 = y, r2 = z.
        let x = Tensor::<3>::from_data(
            TensorData::new(vec![2.0f32, 0.0, 0.0, 1.0, 3.0, 0.0], [1, 1, 6]),
            &flex(),
        );
        let r: Vec<f32> = rot6d_to_matrix(x).into_data().try_to_vec().unwrap();
        let want = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        for (g, w) in r.iter().zip(want) {
            assert!((g - w).abs() < 1e-6, "{r:?}");
        }
    }

    #[test]
    fn matmul3_matches_the_definition() {
        let a: Vec<f32> = (0..9).map(|v| v as f32).collect();
        let b: Vec<f32> = (0..9).map(|v| (v * v) as f32 - 3.0).collect();
        let ta = Tensor::<4>::from_data(TensorData::new(a.clone(), [1, 1, 3, 3]), &flex());
        let tb = Tensor::<4>::from_data(TensorData::new(b.clone(), [1, 1, 3, 3]), &flex());
        let c: Vec<f32> = matmul3(ta, tb).into_data().try_to_vec().unwrap();
        for i in 0..3 {
            for k in 0..3 {
                let want: f32 = (0..3).map(|j| a[3 * i + j] * b[3 * j + k]).sum();
                assert_eq!(c[3 * i + k], want);
            }
        }
    }

    #[test]
    fn invalid_skeletons_and_inputs_are_errors() {
        let cycle = ForwardKinematics::new(&[None, Some(2), Some(1)], &[[0.0; 3]; 3]);
        assert!(
            cycle
                .unwrap_err()
                .to_string()
                .contains("do not reach the root")
        );
        let two_roots = ForwardKinematics::new(&[None, None], &[[0.0; 3]; 2]);
        assert!(
            two_roots
                .unwrap_err()
                .to_string()
                .contains("exactly one root")
        );
        let short = Tensor::<3>::zeros([1, 2, 20], &flex());
        assert!(tree().forward(short).is_err());
    }
}
