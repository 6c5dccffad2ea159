//! [`Contact`]: one active contact of the current state, with its force.

/// A contact point between two geoms, copied out of `mjData.contact` together with the force
/// from `mj_contactForce`.
///
/// Conventions (MuJoCo's): the first row of `frame` is the contact normal, pointing from
/// `geom1` towards `geom2`; the other two rows are tangents. `force` is expressed in that
/// frame: `[normal, tangent1, tangent2, torsional, rolling1, rolling2]`; a positive normal
/// force pushes the geoms apart, i.e. `force` is what `geom1` exerts on `geom2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Contact {
    /// First geom id.
    pub geom1: usize,
    /// Second geom id.
    pub geom2: usize,
    /// Contact point in world coordinates (midpoint between the surfaces).
    pub pos: [f64; 3],
    /// Contact frame, row-major; row 0 is the normal.
    pub frame: [f64; 9],
    /// Signed distance between the surfaces (negative: penetration).
    pub dist: f64,
    /// Contact dimensionality (1: frictionless, 3: sliding friction, 4, 6).
    pub dim: usize,
    /// Force and torque in the contact frame (see the type's documentation).
    pub force: [f64; 6],
}

impl Contact {
    /// The contact normal (world coordinates), from `geom1` towards `geom2`.
    pub fn normal(&self) -> [f64; 3] {
        [self.frame[0], self.frame[1], self.frame[2]]
    }

    /// The force `geom1` exerts on `geom2`, in world coordinates.
    pub fn world_force(&self) -> [f64; 3] {
        self.frame_to_world([self.force[0], self.force[1], self.force[2]])
    }

    /// The torque `geom1` exerts on `geom2` about the contact point, in world coordinates.
    pub fn world_torque(&self) -> [f64; 3] {
        self.frame_to_world([self.force[3], self.force[4], self.force[5]])
    }

    /// `frame^T v`: a vector given in contact-frame components, in world coordinates.
    fn frame_to_world(&self, v: [f64; 3]) -> [f64; 3] {
        let f = &self.frame;
        [
            f[0] * v[0] + f[3] * v[1] + f[6] * v[2],
            f[1] * v[0] + f[4] * v[1] + f[7] * v[2],
            f[2] * v[0] + f[5] * v[1] + f[8] * v[2],
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn world_force_rotates_by_the_transposed_frame() {
        // Normal along +y, tangent1 along +z, tangent2 along +x.
        let c = Contact {
            geom1: 0,
            geom2: 1,
            pos: [0.0; 3],
            frame: [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0],
            dist: 0.0,
            dim: 3,
            force: [10.0, 2.0, -3.0, 0.5, 0.0, 0.0],
        };
        assert_eq!(c.normal(), [0.0, 1.0, 0.0]);
        assert_eq!(c.world_force(), [-3.0, 10.0, 2.0]);
        assert_eq!(c.world_torque(), [0.0, 0.5, 0.0]);
    }
}
