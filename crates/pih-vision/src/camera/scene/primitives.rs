//! The primitives a scene is made of: surfaces ([`Material`], painted [`Mark`]s), the fixture
//! block with its cuts, upright cylinders, boxes, the table and the light.
//!
//! Plain data (what a scene file holds); how rays meet them is `camera::raycast`'s business.
//! Positions are in W or in the fixture frame F, as each field says; metres and radians.

use serde::{Deserialize, Serialize};

/// How a surface reflects light.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Diffuse reflectance of R, G, B, in [0, 1] (linear).
    pub albedo: [f64; 3],
    /// Strength of the specular (Blinn-Phong) highlight, in [0, 1].
    pub specular: f64,
    /// Blinn-Phong exponent.
    pub shininess: f64,
}

/// A painted circle (filled disc or ring) on a flat face: an edge a colour-only detector can take
/// for a hole.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mark {
    /// Centre, m: in F for marks on the fixture, in W (x, y) for marks on the table.
    pub centre_m: [f64; 2],
    /// Outer radius, m.
    pub radius_m: f64,
    /// Width of a ring, m; 0 for a filled disc.
    pub ring_width_m: f64,
    /// Linear colour, in [0, 1].
    pub color: [f64; 3],
}

impl Mark {
    /// Whether the paint covers point (x, y) of its face (the frame of `centre_m`, m).
    pub(crate) fn covers(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.centre_m[0], y - self.centre_m[1]);
        // Most points are far from a mark: the squared distance rejects them without the
        // `hypot`, by a relative margin (1e-9) far beyond its rounding, so no answer changes.
        if dx * dx + dy * dy > self.radius_m * self.radius_m * (1.0 + 1e-9) {
            return false;
        }
        let r = dx.hypot(dy);
        r <= self.radius_m && (self.ring_width_m <= 0.0 || r >= self.radius_m - self.ring_width_m)
    }
}

/// A blind cylindrical cut in the fixture's top face (the hole, or a shallow recess), optionally
/// with a 45° chamfer on its edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cut {
    /// Axis position in F, m.
    pub centre_m: [f64; 2],
    /// Wall radius, m.
    pub radius_m: f64,
    /// Width (= height) of the chamfer, m; 0 for none.
    pub chamfer_m: f64,
    /// Depth below the top face, m.
    pub depth_m: f64,
}

impl Cut {
    /// Radius of the opening in the top face, m.
    pub fn top_radius(&self) -> f64 {
        self.radius_m + self.chamfer_m
    }
}

/// An upright cylinder: a screw head on the fixture, a coin or a can on the table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    /// Axis position in W (x, y), m.
    pub centre_m: [f64; 2],
    /// Radius, m.
    pub radius_m: f64,
    /// Height of its base in W, m.
    pub base_z_m: f64,
    /// Height, m.
    pub height_m: f64,
    /// Surface.
    pub material: Material,
    /// Radius of a dark socket (a screw's hex socket) in the middle of its top, m; 0 for none.
    pub socket_radius_m: f64,
}

/// A box on the table, turned about W's z.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Block {
    /// Centre of its footprint in W (x, y), m.
    pub centre_m: [f64; 2],
    /// Rotation about W's z, rad.
    pub yaw_rad: f64,
    /// Half sizes along its own x and y, and its full height, m.
    pub size_m: [f64; 3],
    /// Height of its base in W, m.
    pub base_z_m: f64,
    /// Surface.
    pub material: Material,
}

/// The fixture: a rectangular block whose top face is the plane z = 0 of W, with the hole at the
/// origin of F, and the distractors that sit on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixtureBlock {
    /// Hole centre (axis on the top face) in W (x, y), m: the origin of F.
    pub hole_centre_m: [f64; 2],
    /// Rotation of F about W's z, rad.
    pub yaw_rad: f64,
    /// Half sizes of the block along F's x and y, m.
    pub half_size_m: [f64; 2],
    /// Height of the block (its base rests on the table at z = −height), m.
    pub height_m: f64,
    /// Surface.
    pub material: Material,
    /// The cuts in its top face: the hole first, then shallow recesses (distractors).
    pub cuts: Vec<Cut>,
    /// Painted circles on its top face.
    pub marks: Vec<Mark>,
}

/// The table the fixture stands on: the plane z = −fixture height.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table {
    /// Height of the table's surface in W, m.
    pub z_m: f64,
    /// Surface.
    pub material: Material,
    /// Wood-like grain: spatial frequency (1/m), direction (rad), contrast in [0, 1], phase.
    pub grain: [f64; 4],
    /// Painted circles on the table.
    pub marks: Vec<Mark>,
}

/// A point light and the ambient (sky) light.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Light {
    /// Position in W, m.
    pub position_m: [f64; 3],
    /// Share of the ambient light in the illumination of an unoccluded, face-on surface, in [0, 1].
    pub ambient: f64,
    /// Colour of the light (multiplies the albedo), linear.
    pub color: [f64; 3],
}
