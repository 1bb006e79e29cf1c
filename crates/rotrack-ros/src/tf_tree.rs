//! The static transforms of `/tf_static` as a forest, and the pose between two frames.

use std::collections::BTreeMap;

use rotrack_camera::align::Pose;
use rotrack_core::rotation::{mat_mul, mat_vec, transpose, Mat3};

use crate::msgs::{self};

/// Static transforms as a forest: each child's pose in its parent (transforms with non-finite
/// entries or a zero quaternion are ignored; a later transform of the same child replaces it).
pub struct TfTree {
    parent: BTreeMap<String, (String, Pose)>,
}

fn quat_to_rot(q: [f64; 4]) -> Mat3 {
    let n = (q.iter().map(|v| v * v).sum::<f64>()).sqrt();
    let (x, y, z, w) = if n > 0.0 {
        (q[0] / n, q[1] / n, q[2] / n, q[3] / n)
    } else {
        (0.0, 0.0, 0.0, 1.0)
    };
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

impl TfTree {
    /// The forest of these transforms.
    pub fn new(tf: &[msgs::TransformStamped]) -> Self {
        let mut parent = BTreeMap::new();
        for t in tf {
            let q = t.transform.rotation;
            if !q
                .iter()
                .chain(t.transform.translation.iter())
                .all(|v| v.is_finite())
                || q.iter().all(|&v| v == 0.0)
            {
                continue;
            }
            parent.insert(
                strip(&t.child_frame_id).to_string(),
                (
                    strip(&t.header.frame_id).to_string(),
                    Pose {
                        rotation: quat_to_rot(q),
                        translation: t.transform.translation,
                    },
                ),
            );
        }
        TfTree { parent }
    }

    /// The edges `parent -> child`, comma separated (`none` when empty), for error messages.
    pub fn frames(&self) -> String {
        if self.parent.is_empty() {
            return "none".into();
        }
        self.parent
            .iter()
            .map(|(c, (p, _))| format!("{p} -> {c}"))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The pose of `frame` in its tree's root, and the root's name.
    fn to_root(&self, frame: &str) -> (String, Pose) {
        let mut pose = Pose {
            rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            translation: [0.0; 3],
        };
        let mut cur = strip(frame).to_string();
        for _ in 0..64 {
            let Some((p, t)) = self.parent.get(&cur) else {
                break;
            };
            // x_parent = R x_cur + t; composed: x_root = R_p (R x + t) + t_p.
            let rot = mat_mul(&t.rotation, &pose.rotation);
            let tr = mat_vec(&t.rotation, &pose.translation);
            pose = Pose {
                rotation: rot,
                translation: [
                    tr[0] + t.translation[0],
                    tr[1] + t.translation[1],
                    tr[2] + t.translation[2],
                ],
            };
            cur = p.clone();
        }
        (cur, pose)
    }

    /// The transform taking `from` coordinates into `to` coordinates, when both are in one tree.
    pub fn pose(&self, from: &str, to: &str) -> Option<Pose> {
        if strip(from).is_empty() || strip(to).is_empty() {
            return None;
        }
        if strip(from) == strip(to) {
            return Some(self.to_root("").1);
        }
        let (ra, a) = self.to_root(from);
        let (rb, b) = self.to_root(to);
        if ra != rb {
            return None;
        }
        // x_root = Ra x_from + ta = Rb x_to + tb  ⇒  x_to = Rbᵀ Ra x_from + Rbᵀ (ta - tb).
        let rbt = transpose(&b.rotation);
        let d = [
            a.translation[0] - b.translation[0],
            a.translation[1] - b.translation[1],
            a.translation[2] - b.translation[2],
        ];
        Some(Pose {
            rotation: mat_mul(&rbt, &a.rotation),
            translation: mat_vec(&rbt, &d),
        })
    }
}

fn strip(frame: &str) -> &str {
    frame.trim_start_matches('/')
}
