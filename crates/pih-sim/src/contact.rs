//! Contact between the peg and the fixture: an elastic foundation (Winkler layer) sampled from
//! both sides.
//!
//! - Each sample of the peg's surface that penetrates one of the fixture's faces carries a normal
//!   pressure proportional to its penetration (the foundation modulus, Pa/m) over the area it
//!   stands for, times the share of its footprint the face supports.
//! - Each sample of the fixture's rounded convex edges that penetrates the peg carries the line
//!   load of a cylinder of the fillet's radius pressed into the same foundation,
//!   q = 4/3 k δ √(2 r δ) per unit length, the integral of the foundation's pressure over the
//!   fillet's contact width.
//!
//! Both get Hunt-Crossley damping and a tangential elastic displacement (their stick state)
//! capped by Coulomb's law. The wrench is the sum over the samples actually in contact: it comes
//! from the geometry in contact, nothing else.
//!
//! The integrator is implicit, so [`ContactModel::evaluate`] also returns the contact's stiffness
//! and damping projected for a step of length h. Nothing here allocates after construction.
//!
//! Where the processor has AVX2 the integral runs a build of itself that takes the candidate
//! samples, the peg's and the fixture's edges', four at a time through their transforms, queries,
//! normal laws and stick states ([`crate::lanes`]), each lane with the scalar operations in their
//! order. Each lane keeps its own sums of the wrench and stiffness terms, added up at the end: the
//! same terms in another order of addition, so the wide build's loads are the scalar build's to
//! rounding (a few units in the last place), not bit for bit. Results are therefore the same
//! bits on every run on one machine, whatever the thread count, but may differ in their last bits
//! between a processor with AVX2 and one without. The wide build keeps its candidates in quads,
//! field by field, stick states included, and takes them in two loops: each quad's transform,
//! query and normal law first, then the stick states and sums of the quads that touch. A single
//! loop was longer than the processor looks ahead, so the quads' chains of square roots and
//! divisions ran one after another.
//!
//! Most samples are far from contact most of the time, and a control step moves the peg by
//! micrometres. The model therefore keeps a list of the samples that could touch before the peg
//! has moved a set distance (a Verlet list, as molecular dynamics keeps its neighbours), and
//! tests only those until the distance travelled, bounded from the poses, uses it up. The list
//! holds every sample a full pass would test, in the same order, so the scalar build's wrench and
//! stiffness are those of the full pass bit for bit. The wide build takes the list's samples in
//! fours, so the order of its sums, and with it their last bits, follow the list.

#[cfg(target_arch = "x86_64")]
use std::ops::Not;

use nalgebra::{Matrix3, Matrix6, Point3, Rotation3, Vector3, Vector6};

use crate::config::ContactConfig;
use crate::fixture::{EdgeSample, Fixture};
#[cfg(target_arch = "x86_64")]
use crate::lanes::{Avx2, F4, LANES, V4};
#[cfg(target_arch = "x86_64")]
use crate::peg::SurfaceSample;
use crate::peg::{PegShape, PegSurface};

/// What the contact contributes to one implicit step, about the body's reference point O (the
/// centre of the tip), axes of W.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactLoad {
    /// Wrench of the fixture on the peg at the current pose [f; m about O], N and N·m.
    pub wrench: Vector6<f64>,
    /// The linear contact model's wrench at the current pose, which the implicit step
    /// extrapolates: `wrench` plus the pull of gaps the step is about to close (speculative
    /// samples), so that a step starting out of contact still meets the contact's stiffness.
    pub solver_wrench: Vector6<f64>,
    /// h²·K: the contact's stiffness for a step of length h, in the body's generalised
    /// coordinates [δp; δθ]. (Its Hunt-Crossley damping stays explicit: at the control step its
    /// share of the implicit matrix, h·c against h²·k, is δ·d/h, below 1e-3.)
    pub step_matrix: Matrix6<f64>,
    /// K·[v; ω]: the contact's stiffness applied to the body's velocity.
    pub stiffness_velocity: Vector6<f64>,
    /// Number of samples in contact or about to be.
    pub active: usize,
}

/// A sample's normal law at its current penetration.
struct NormalLaw {
    /// Normal force, N (≥ 0).
    f_n: f64,
    /// The linear model the implicit step uses at this pose, N: the force itself, or for a gap
    /// the step may close, stiffness times the (negative) penetration.
    f_lin: f64,
    /// Normal stiffness, N/m.
    k_n: f64,
    /// Tangential stiffness, N/m.
    k_t: f64,
    /// Stored energy, J (computed only where it is asked for).
    energy: f64,
}

/// A sample's tangential stick state.
#[derive(Debug, Clone, Copy, Default)]
struct Stick {
    /// Tangential elastic displacement relative to the other body, W, m.
    anchor: Vector3<f64>,
    /// Step at which the sample was last in contact, to forget the state after separation.
    last_contact: u64,
}

/// Sums of one evaluation.
#[derive(Default)]
struct Sums {
    wrench: Vector6<f64>,
    /// Solver wrench minus wrench: the speculative samples' pull.
    speculative: Vector6<f64>,
    /// Row-major packed lower triangle of Σ (k_n - w_t) g gᵀ.
    lower: [f64; 21],
    /// Σ w_t, Σ w_t r, and the packed lower triangle of Σ w_t r rᵀ (tangential stick stiffness),
    /// assembled into Jᵀ J at the end.
    s0: f64,
    s1: Vector3<f64>,
    s2: [f64; 6],
    energy: f64,
    /// Samples in contact or about to be.
    active: usize,
}

/// A run of consecutive edge samples with a sphere (W) that contains them.
#[derive(Debug, Clone)]
struct EdgeArc {
    centre: Point3<f64>,
    radius: f64,
    samples: std::ops::Range<usize>,
}

/// The body's pose and motion for one evaluation (W), and the step's reach (m).
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Motion<'a> {
    p: &'a Vector3<f64>,
    rm: &'a Matrix3<f64>,
    v: &'a Vector3<f64>,
    w: &'a Vector3<f64>,
    h: f64,
    reach: f64,
}

/// Largest number of edge samples in one culling arc.
const EDGE_ARC_SAMPLES: usize = 6;

/// How far from contact, beyond the step's reach, a sample may be and still be put on the list of
/// candidates, m. A larger margin gathers the list less often and tests more samples at each
/// step. A gathering costs 2,400 instructions at rest and 8,000 in the episodes (as testing 25
/// to 80 samples once), and it is rare at this margin: one step in 13 along the unit test's
/// path, which moves 5 µm a step; 160 of the 24,300 steps of `pih bench --steps 2000`, its
/// approach included; 687 of the 112,700 cycles of 16 full `lab` episodes. The list holds few
/// samples beyond those in contact (43, of which 37 touch, while the peg rests on the edge). A
/// margin of 0.3 mm gathered 2.7 times less often but kept 48 samples on the list at rest: 1.4 %
/// more instructions in the bench, 1.8 % more in the episodes (callgrind).
const GATHER_MARGIN: f64 = 1e-4;

/// The samples that may touch the fixture before the peg has moved `margin` from where they were
/// gathered, and how far it has moved since.
#[derive(Debug, Clone)]
struct Candidates {
    /// Indices of peg-surface samples, ascending. Its capacity is every sample's: no push
    /// allocates.
    surface: Vec<u32>,
    /// Indices of fixture-edge samples, ascending, with the same capacity.
    edges: Vec<u32>,
    /// Distance from contact beyond which a sample was left out, m.
    margin: f64,
    /// Upper bound of how far any sample (of either body) has moved relative to the other body
    /// since the gathering, m.
    travel: f64,
    /// Sum of the translations of O since the gathering, m.
    shift: f64,
    /// Farthest distance of an edge sample from O at the gathering, m.
    far: f64,
    /// Pose (p, R) at the last evaluation; absent before the first.
    last: Option<(Vector3<f64>, Matrix3<f64>)>,
    /// `surface` four at a time, field by field, for the wide build (empty in the scalar one).
    #[cfg(target_arch = "x86_64")]
    surface_quads: Vec<SurfaceQuad>,
    /// `edges` four at a time, field by field, for the wide build (empty in the scalar one).
    #[cfg(target_arch = "x86_64")]
    edge_quads: Vec<EdgeQuad>,
}

/// Four candidates of the peg's surface, field by field (P, m): what the wide build loads for
/// them, laid out so that each field of the four is one load. Lanes past `len` repeat the last
/// candidate; whatever they compute is masked out.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
struct SurfaceQuad {
    /// The samples' indices, which are also their stick states'.
    index: [usize; LANES],
    /// Number of candidates in the quad, 1 to 4.
    len: usize,
    /// Positions, P, m: x, y and z of the four.
    position: [[f64; LANES]; 3],
    /// Outward unit normals, P.
    normal: [[f64; LANES]; 3],
    /// Footprint radii, m.
    footprint: [f64; LANES],
    /// Areas, m².
    area: [f64; LANES],
    /// The samples' stick states while the list lasts.
    sticks: StickLanes,
}

/// Four samples' stick states ([`Stick`]), field by field: the wide build keeps the candidates'
/// here while the list lasts, and puts them back before it gathers the next.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
struct StickLanes {
    /// Tangential elastic displacements, W, m: x, y and z of the four.
    anchor: [[f64; LANES]; 3],
    /// Steps at which the samples were last in contact.
    last_contact: [u64; LANES],
}

#[cfg(target_arch = "x86_64")]
impl StickLanes {
    /// The stick states `sticks[i]` of the indices `index`.
    fn new(sticks: &[Stick], index: [usize; LANES]) -> Self {
        let anchor = |c: fn(&Vector3<f64>) -> f64| index.map(|i| c(&sticks[i].anchor));
        Self {
            anchor: [anchor(|a| a.x), anchor(|a| a.y), anchor(|a| a.z)],
            last_contact: index.map(|i| sticks[i].last_contact),
        }
    }

    /// Writes the first `len` lanes back to `sticks[index[l]]`.
    fn put_back(&self, sticks: &mut [Stick], index: [usize; LANES], len: usize) {
        for (l, &i) in index.iter().enumerate().take(len) {
            sticks[i] = Stick {
                anchor: Vector3::new(self.anchor[0][l], self.anchor[1][l], self.anchor[2][l]),
                last_contact: self.last_contact[l],
            };
        }
    }
}

#[cfg(target_arch = "x86_64")]
impl SurfaceQuad {
    /// The quad of the candidates `chunk` (one to four indices into `samples`, and into
    /// `sticks`).
    fn new(samples: &[SurfaceSample], sticks: &[Stick], chunk: &[u32]) -> Self {
        let index: [usize; LANES] = std::array::from_fn(|l| chunk[l.min(chunk.len() - 1)] as usize);
        let field = |f: fn(&SurfaceSample) -> f64| index.map(|i| f(&samples[i]));
        Self {
            index,
            len: chunk.len(),
            position: [
                field(|s| s.position.x),
                field(|s| s.position.y),
                field(|s| s.position.z),
            ],
            normal: [
                field(|s| s.normal.x),
                field(|s| s.normal.y),
                field(|s| s.normal.z),
            ],
            footprint: field(|s| s.footprint),
            area: field(|s| s.area),
            sticks: StickLanes::new(sticks, index),
        }
    }
}

/// Four candidates of the fixture's edges, field by field (W, m), as [`SurfaceQuad`] holds the
/// peg's.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
struct EdgeQuad {
    /// The samples' indices into the model's edges.
    index: [usize; LANES],
    /// Number of candidates in the quad, 1 to 4.
    len: usize,
    /// Points on the spines, W, m.
    position: [[f64; LANES]; 3],
    /// Fillet radii, m.
    radius: [f64; LANES],
    /// Lengths of edge the samples stand for, m.
    length: [f64; LANES],
    /// The two faces' outward unit normals, W.
    normals: [[[f64; LANES]; 3]; 2],
    /// The samples' stick states while the list lasts (the model's, from `offset` on).
    sticks: StickLanes,
}

#[cfg(target_arch = "x86_64")]
impl EdgeQuad {
    /// The quad of the candidates `chunk` (one to four indices into `edges`), whose stick states
    /// are `sticks[offset + index]`.
    fn new(edges: &[EdgeSample], sticks: &[Stick], offset: usize, chunk: &[u32]) -> Self {
        let index: [usize; LANES] = std::array::from_fn(|l| chunk[l.min(chunk.len() - 1)] as usize);
        let field = |f: &dyn Fn(&EdgeSample) -> f64| index.map(|i| f(&edges[i]));
        let normal = |k: usize| {
            [
                field(&|e| e.normals[k].x),
                field(&|e| e.normals[k].y),
                field(&|e| e.normals[k].z),
            ]
        };
        Self {
            index,
            len: chunk.len(),
            position: [
                field(&|e| e.position.x),
                field(&|e| e.position.y),
                field(&|e| e.position.z),
            ],
            radius: field(&|e| e.radius),
            length: field(&|e| e.length),
            normals: [normal(0), normal(1)],
            sticks: StickLanes::new(sticks, index.map(|i| offset + i)),
        }
    }
}

impl Candidates {
    fn new(surface: usize, edges: usize) -> Self {
        Self {
            surface: Vec::with_capacity(surface),
            edges: Vec::with_capacity(edges),
            margin: 0.0,
            travel: 0.0,
            shift: 0.0,
            far: 0.0,
            last: None,
            #[cfg(target_arch = "x86_64")]
            surface_quads: Vec::with_capacity(surface.div_ceil(LANES)),
            #[cfg(target_arch = "x86_64")]
            edge_quads: Vec::with_capacity(edges.div_ceil(LANES)),
        }
    }

    /// Accounts for the move to (p, R) and says whether the list still holds every sample that
    /// can come within `reach` of contact in the coming step. `extent` bounds the distance of the
    /// peg's samples from O, m.
    fn still_cover(
        &mut self,
        p: &Vector3<f64>,
        rm: &Matrix3<f64>,
        reach: f64,
        extent: f64,
    ) -> bool {
        let Some((p0, r0)) = self.last.replace((*p, *rm)) else {
            return false;
        };
        // A point at r from O moves by at most |Δp| + ‖ΔR‖ |r|; the Frobenius norm bounds the
        // spectral one. A fixture point is at most `far` plus the shifts since from O.
        let dp = (p - p0).norm();
        self.shift += dp;
        let lever = extent.max(self.far + self.shift);
        self.travel += dp + (rm - r0).norm() * lever;
        // Written so that a NaN pose gathers again.
        self.travel + reach <= self.margin
    }
}

/// The contact model's parameters and state for one peg against one fixture.
#[derive(Debug, Clone)]
pub struct ContactModel {
    surface: PegSurface,
    shape: PegShape,
    edges: Vec<EdgeSample>,
    edge_arcs: Vec<EdgeArc>,
    params: ContactConfig,
    /// Stick state of each sample: surface samples, then edge samples.
    sticks: Vec<Stick>,
    step: u64,
    /// Length of the previous step, s: the stick states advance by it at the next evaluation.
    last_h: f64,
    /// Index of the first ring of the cylindrical side (all later rings have the same radius).
    side_start: usize,
    /// Square of the distance from the peg's axis beyond which no edge sample can touch it, m².
    clear_radius2: f64,
    /// Farthest distance of a surface sample from O, m.
    extent: f64,
    /// The samples that can touch in the coming steps.
    candidates: Candidates,
    /// The processor's AVX2, where it has it: the integral then runs its wide build.
    #[cfg(target_arch = "x86_64")]
    avx2: Option<Avx2>,
    /// The wide build's quads that touch at this step, surface's first; room for every quad.
    #[cfg(target_arch = "x86_64")]
    touching: Vec<Touching>,
}

impl ContactModel {
    /// A model of the peg (`surface`, `shape`) against a fixture's rounded `edges`.
    pub fn new(
        surface: PegSurface,
        shape: PegShape,
        edges: Vec<EdgeSample>,
        params: ContactConfig,
    ) -> Self {
        let n = surface.samples.len() + edges.len();
        let outer = surface.rings.last().map_or(0.0, |r| r.radius);
        let side_start = surface.rings.len()
            - surface
                .rings
                .iter()
                .rev()
                .take_while(|r| r.radius == outer)
                .count();
        let edge_arcs = edges
            .chunks(EDGE_ARC_SAMPLES)
            .enumerate()
            .map(|(i, chunk)| {
                let sum: Vector3<f64> = chunk.iter().map(|e| e.position.coords).sum();
                let centre = Point3::from(sum / chunk.len() as f64);
                let radius = chunk
                    .iter()
                    .map(|e| (e.position - centre).norm() + e.radius)
                    .fold(0.0, f64::max);
                let start = i * EDGE_ARC_SAMPLES;
                EdgeArc {
                    centre,
                    radius,
                    samples: start..start + chunk.len(),
                }
            })
            .collect();
        let clear_radius2 = (outer + edges.iter().map(|e| e.radius).fold(0.0, f64::max)).powi(2);
        let extent = surface
            .samples
            .iter()
            .map(|s| s.position.coords.norm())
            .fold(0.0, f64::max);
        let candidates = Candidates::new(surface.samples.len(), edges.len());
        #[cfg(target_arch = "x86_64")]
        let quads = surface.samples.len().div_ceil(LANES) + edges.len().div_ceil(LANES);
        Self {
            surface,
            shape,
            edges,
            edge_arcs,
            params,
            sticks: vec![Stick::default(); n],
            step: 1,
            last_h: 0.0,
            side_start,
            clear_radius2,
            extent,
            candidates,
            #[cfg(target_arch = "x86_64")]
            avx2: Avx2::detect(),
            #[cfg(target_arch = "x86_64")]
            touching: Vec::with_capacity(quads),
        }
    }

    /// Sets the Coulomb coefficient for the next evaluations (friction that varies with the
    /// attempt and with position).
    pub fn set_friction(&mut self, friction: f64) {
        self.params.friction = friction;
    }

    /// The sampled surface.
    pub fn surface(&self) -> &PegSurface {
        &self.surface
    }

    /// Evaluates the contact for the body at position `p` (of O, W) and orientation `rot` (P to W)
    /// moving with velocity `v` and angular velocity `w` (W), for an implicit step of length `h`.
    /// The fixture must be the one whose edges the model holds, at every call: the model
    /// remembers which samples can touch it.
    ///
    /// Samples not yet touching but closing a gap the step would cross are included with their
    /// stiffness and the (pulling) force of the linear model at their gap, so that a step that
    /// starts out of contact cannot run deep into it. A sample's stick state first advances by
    /// the displacement of its point over the previous step, taken with the velocity that step
    /// ended with (the backward-Euler update the implicit step assumed).
    pub fn evaluate<F: Fixture + ?Sized>(
        &mut self,
        fixture: &F,
        p: &Vector3<f64>,
        rot: &Rotation3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        h: f64,
    ) -> ContactLoad {
        self.integrate::<false, F>(fixture, p, rot, v, w, h).0
    }

    /// [`Self::evaluate`], and the elastic energy the contact stores after the evaluation (normal
    /// and stick springs), J. A diagnostic: the control cycle's evaluations leave the energy out,
    /// which spares them 5 % of their instructions (`pih bench` under callgrind).
    pub fn evaluate_with_energy<F: Fixture + ?Sized>(
        &mut self,
        fixture: &F,
        p: &Vector3<f64>,
        rot: &Rotation3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        h: f64,
    ) -> (ContactLoad, f64) {
        self.integrate::<true, F>(fixture, p, rot, v, w, h)
    }

    /// [`Self::evaluate`], with the elastic energy where `ENERGY` (else 0), for callers that
    /// choose at compile time.
    #[inline(always)]
    pub(crate) fn integrate<const ENERGY: bool, F: Fixture + ?Sized>(
        &mut self,
        fixture: &F,
        p: &Vector3<f64>,
        rot: &Rotation3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        h: f64,
    ) -> (ContactLoad, f64) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2.is_some() {
            // SAFETY: `avx2` is only set where the processor has AVX2 (`Avx2::detect`).
            return unsafe { self.integrate_avx2::<ENERGY, F>(fixture, p, rot, v, w, h) };
        }
        self.integrate_with::<ENERGY, false, F>(fixture, p, rot, v, w, h)
    }

    /// The integral's wide build: the peg's samples four at a time ([`crate::lanes`]), and all
    /// of it compiled for AVX2. The scalar build's loads to rounding (its sums' order differs).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn integrate_avx2<const ENERGY: bool, F: Fixture + ?Sized>(
        &mut self,
        fixture: &F,
        p: &Vector3<f64>,
        rot: &Rotation3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        h: f64,
    ) -> (ContactLoad, f64) {
        self.integrate_with::<ENERGY, true, F>(fixture, p, rot, v, w, h)
    }

    /// The integral, with the peg's samples in lanes where `WIDE` (and the processor has AVX2),
    /// else one at a time.
    #[inline(always)]
    fn integrate_with<const ENERGY: bool, const WIDE: bool, F: Fixture + ?Sized>(
        &mut self,
        fixture: &F,
        p: &Vector3<f64>,
        rot: &Rotation3<f64>,
        v: &Vector3<f64>,
        w: &Vector3<f64>,
        h: f64,
    ) -> (ContactLoad, f64) {
        self.step += 1;
        let (step, friction) = (self.step, self.params.friction);
        let rm: Matrix3<f64> = *rot.matrix();
        let top = fixture.top();
        let (kf, damping) = (self.params.foundation_modulus, self.params.damping);
        let mut sums = Sums::default();
        let h_prev = self.last_h;
        self.last_h = h;
        // No point of the peg moves farther than this during the step.
        let reach = h * (v.norm() + w.norm() * self.extent);

        if !self.candidates.still_cover(p, &rm, reach, self.extent) {
            self.gather(fixture, p, &rm, reach);
        }

        // Peg surface against the fixture's faces; in the wide build the fixture's edges as well
        // (after them, as the scalar loops take them), and the scalar loops below take nothing.
        #[cfg(target_arch = "x86_64")]
        let wide = match self.avx2 {
            Some(avx2) if WIDE => {
                let motion = Motion {
                    p,
                    rm: &rm,
                    v,
                    w,
                    h,
                    reach,
                };
                // First every quad's terms, then their stick states and sums: two short loops,
                // whose iterations the processor overlaps, in place of one long one.
                self.touching.clear();
                self.surface_lanes::<F>(avx2, fixture, &motion);
                let surface = self.touching.len();
                self.edge_lanes(avx2, &motion);
                let mut lanes = LaneSums::new(avx2);
                let quads = &mut self.candidates;
                for (k, t) in self.touching.iter().enumerate() {
                    let sticks = if k < surface {
                        &mut quads.surface_quads[t.quad].sticks
                    } else {
                        &mut quads.edge_quads[t.quad].sticks
                    };
                    add_lanes::<ENERGY>(
                        &mut lanes, sticks, t.live, step, friction, &t.terms, h_prev,
                    );
                }
                sums = lanes.total();
                true
            }
            _ => false,
        };
        #[cfg(not(target_arch = "x86_64"))]
        let wide = false;
        let one_by_one: &[u32] = if wide { &[] } else { &self.candidates.surface };
        for &index in one_by_one {
            let index = index as usize;
            let s = &self.surface.samples[index];
            let r = mat_vec(&rm, &s.position.coords);
            let x = Point3::from(p + r);
            if x.z >= top + reach {
                continue;
            }
            let normal = mat_vec(&rm, &s.normal);
            let Some(pen) = fixture.contact(&x, &normal, s.footprint, reach) else {
                continue;
            };
            let n = pen.normal;
            let vi = v + w.cross(&r);
            let rate = -vi.dot(&n);
            if pen.depth <= 0.0 && pen.depth + h * rate <= 0.0 {
                continue;
            }
            let k = kf * s.area * pen.coverage;
            let law = if pen.depth > 0.0 {
                let f = k * pen.depth * (1.0 + damping * rate);
                NormalLaw {
                    f_n: f,
                    f_lin: f,
                    k_n: k * (1.0 + damping * rate),
                    k_t: self.params.tangential_ratio * k,
                    energy: 0.5 * k * pen.depth * pen.depth,
                }
            } else {
                NormalLaw {
                    f_n: 0.0,
                    f_lin: k * pen.depth,
                    k_n: k,
                    k_t: 0.0,
                    energy: 0.0,
                }
            };
            let stick = &mut self.sticks[index];
            add::<ENERGY>(&mut sums, stick, step, friction, r, n, vi, law, h_prev);
        }

        // The fixture's rounded edges against the peg. Their line load starts softly (as δ^1.5),
        // so they need no speculative treatment.
        let rt = rm.transpose();
        let offset = self.surface.samples.len();
        let one_by_one: &[u32] = if wide { &[] } else { &self.candidates.edges };
        for &e in one_by_one {
            let e = e as usize;
            let edge = &self.edges[e];
            let x = Point3::from(mat_vec(&rt, &(edge.position.coords - p)));
            // Below the tip's plane, or wide of the side: clear of the peg.
            if x.z <= -edge.radius
                || x.x * x.x + x.y * x.y >= self.clear_radius2
                || self.shape.distance_bound(&x) >= edge.radius
            {
                continue;
            }
            let (d, g) = self.shape.signed_distance(&x);
            if d >= edge.radius {
                continue;
            }
            // The fillet meets the peg along -g; that must be one of the fillet's own normals,
            // not one of the faces it joins (those contacts belong to the surface samples).
            let n = -mat_vec(&rm, &g);
            let [na, nb] = edge.normals;
            let spine = na.cross(&nb);
            if na.cross(&n).dot(&spine) < 0.0 || n.cross(&nb).dot(&spine) < 0.0 {
                continue;
            }
            let depth = edge.radius - d;
            let r = edge.position.coords + n * d - p;
            let vi = v + w.cross(&r);
            let rate = -vi.dot(&n);
            let width = (2.0 * edge.radius * depth).sqrt();
            let q = 4.0 / 3.0 * kf * depth * width * edge.length;
            let k_n = 2.0 * kf * width * edge.length;
            let f = q * (1.0 + damping * rate);
            let law = NormalLaw {
                f_n: f,
                f_lin: f,
                k_n: k_n * (1.0 + damping * rate),
                k_t: self.params.tangential_ratio * k_n,
                energy: 0.4 * q * depth,
            };
            let stick = &mut self.sticks[offset + e];
            add::<ENERGY>(&mut sums, stick, step, friction, r, n, vi, law, h_prev);
        }

        let mut k = Matrix6::zeros();
        let mut idx = 0;
        for i in 0..6 {
            for j in 0..=i {
                k[(i, j)] = sums.lower[idx];
                k[(j, i)] = sums.lower[idx];
                idx += 1;
            }
        }
        // w_t Jᵀ J summed: [[Σw I, -[Σwr]×], [[Σwr]×, Σw(|r|² I - r rᵀ)]].
        let [a, b, c, d, e, f] = sums.s2;
        let rr = Matrix3::new(a, b, d, b, c, e, d, e, f);
        let cross = sums.s1.cross_matrix();
        let mut jtj = Matrix6::zeros();
        jtj.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * sums.s0));
        jtj.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-cross));
        jtj.fixed_view_mut::<3, 3>(3, 0).copy_from(&cross);
        jtj.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(Matrix3::identity() * rr.trace() - rr));
        k += jtj;
        let twist = Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z);
        let load = ContactLoad {
            wrench: sums.wrench,
            solver_wrench: sums.wrench + sums.speculative,
            step_matrix: k * (h * h),
            stiffness_velocity: k * twist,
            active: sums.active,
        };
        (load, sums.energy)
    }

    /// The first pass of [`Self::integrate_with`] over the peg-surface quads: positions,
    /// normals, the fixture's queries and the normal laws, all in lanes; each quad with a sample
    /// that touches or may in the step goes into `touching`, for [`add_lanes`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn surface_lanes<F: Fixture + ?Sized>(&mut self, avx2: Avx2, fixture: &F, motion: &Motion<'_>) {
        let Motion {
            p,
            rm,
            v,
            w,
            h,
            reach,
        } = *motion;
        let (kf, damping) = (self.params.foundation_modulus, self.params.damping);
        let kt_ratio = self.params.tangential_ratio;
        let top_reach = avx2.splat(fixture.top() + reach);
        let zero = avx2.splat(0.0);
        for (index, quad) in self.candidates.surface_quads.iter().enumerate() {
            let position = V4::load(avx2, &quad.position);
            let r = V4::transformed(rm, &position);
            let x = V4 {
                x: r.x + p.x,
                y: r.y + p.y,
                z: r.z + p.z,
            };
            let below = x.z.ge(top_reach).not();
            if !below.any() {
                continue;
            }
            let normal = V4::transformed(rm, &V4::load(avx2, &quad.normal));
            let pen = fixture.contact_lanes(&x, &normal, avx2.lanes(quad.footprint), reach);
            let n = pen.normal;
            // vi = v + w × r and rate = -vi · n, in nalgebra's order of operations.
            let vi = V4 {
                x: (w.y * r.z - w.z * r.y) + v.x,
                y: (w.z * r.x - w.x * r.z) + v.y,
                z: (w.x * r.y - w.y * r.x) + v.z,
            };
            let rate = -(vi.x * n.x + vi.y * n.y + vi.z * n.z);
            let depth = pen.depth;
            let opening = depth.le(zero).and((depth + rate * h).le(zero)).not();
            let touch = below.and(pen.hit).and(opening).bits();
            if touch == 0 {
                continue;
            }
            let k = avx2.lanes(quad.area) * kf * pen.coverage;
            let pressed = depth.gt(zero);
            let damped = rate * damping + 1.0;
            let f = k * depth * damped;
            let law = LawLanes {
                f_n: F4::select(pressed, f, zero),
                f_lin: F4::select(pressed, f, k * depth),
                k_n: F4::select(pressed, k * damped, k),
                k_t: F4::select(pressed, k * kt_ratio, zero),
                energy: F4::select(pressed, k * 0.5 * depth * depth, zero),
            };
            self.touching.push(Touching {
                quad: index,
                live: touch & ((1 << quad.len) - 1),
                terms: Terms { r, n, vi, law },
            });
        }
    }

    /// The first pass of [`Self::integrate_with`] over the fixture-edge quads: transforms,
    /// culling, the peg's signed distance, the fillet's test and the line load, all in lanes;
    /// each quad with a sample in contact goes into `touching`, for [`add_lanes`].
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn edge_lanes(&mut self, avx2: Avx2, motion: &Motion<'_>) {
        let Motion { p, rm, v, w, .. } = *motion;
        let rt = rm.transpose();
        let (kf, damping) = (self.params.foundation_modulus, self.params.damping);
        let kt_ratio = self.params.tangential_ratio;
        let zero = avx2.splat(0.0);
        for (index, quad) in self.candidates.edge_quads.iter().enumerate() {
            let position = V4::load(avx2, &quad.position);
            let offset_o = V4 {
                x: position.x - p.x,
                y: position.y - p.y,
                z: position.z - p.z,
            };
            let x = V4::transformed(&rt, &offset_o);
            let radius = avx2.lanes(quad.radius);
            // Below the tip's plane, or wide of the side: clear of the peg.
            let clear =
                x.z.le(-radius)
                    .or((x.x * x.x + x.y * x.y).ge(avx2.splat(self.clear_radius2)))
                    .or(self.shape.distance_bound_lanes(&x).ge(radius));
            let live = (1u32 << quad.len) - 1;
            if clear.bits() & live == live {
                continue;
            }
            let (d, g) = self.shape.signed_distance_lanes(&x);
            let g = V4::transformed(rm, &g);
            let n = V4 {
                x: -g.x,
                y: -g.y,
                z: -g.z,
            };
            // The fillet meets the peg along -g; that must be one of the fillet's own normals,
            // not one of the faces it joins (those contacts belong to the surface samples).
            let na = V4::load(avx2, &quad.normals[0]);
            let nb = V4::load(avx2, &quad.normals[1]);
            let spine = na.cross(&nb);
            let between = na
                .cross(&n)
                .dot(&spine)
                .lt(zero)
                .not()
                .and(n.cross(&nb).dot(&spine).lt(zero).not());
            let touch = clear.not().and(d.ge(radius).not()).and(between).bits() & live;
            if touch == 0 {
                continue;
            }
            let depth = radius - d;
            let r = V4 {
                x: (position.x + n.x * d) - p.x,
                y: (position.y + n.y * d) - p.y,
                z: (position.z + n.z * d) - p.z,
            };
            let vi = V4 {
                x: (w.y * r.z - w.z * r.y) + v.x,
                y: (w.z * r.x - w.x * r.z) + v.y,
                z: (w.x * r.y - w.y * r.x) + v.z,
            };
            let rate = -(vi.x * n.x + vi.y * n.y + vi.z * n.z);
            let width = (radius * 2.0 * depth).sqrt();
            let length = avx2.lanes(quad.length);
            let q = avx2.splat(4.0 / 3.0 * kf) * depth * width * length;
            let k_n = avx2.splat(2.0 * kf) * width * length;
            let damped = rate * damping + 1.0;
            let f = q * damped;
            let law = LawLanes {
                f_n: f,
                f_lin: f,
                k_n: k_n * damped,
                k_t: k_n * kt_ratio,
                energy: q * 0.4 * depth,
            };
            self.touching.push(Touching {
                quad: index,
                live: touch,
                terms: Terms { r, n, vi, law },
            });
        }
    }

    /// Gathers the candidates at the pose (p, R) of O: every sample that is within the margin of
    /// contact, the margin being [`GATHER_MARGIN`] beyond the coming step's `reach`. The tests are
    /// those of a full pass with the margin in place of the reach. Each compares a lower bound of
    /// a distance that changes by no more than the samples move, so a sample left out cannot
    /// pass the full pass's tests until the samples have travelled the margin less the reach.
    fn gather<F: Fixture + ?Sized>(
        &mut self,
        fixture: &F,
        p: &Vector3<f64>,
        rm: &Matrix3<f64>,
        reach: f64,
    ) {
        let margin = reach + GATHER_MARGIN;
        #[cfg(target_arch = "x86_64")]
        self.put_back_sticks();
        let list = &mut self.candidates;
        list.surface.clear();
        list.edges.clear();
        list.margin = margin;
        list.travel = 0.0;
        list.shift = 0.0;
        let axis = rm.column(2).into_owned();
        let tilt = (1.0 - axis.z * axis.z).max(0.0).sqrt();
        let top = fixture.top();
        for ring_index in 0..self.surface.rings.len() {
            let ring = &self.surface.rings[ring_index];
            let z_min = p.z + axis.z * ring.height - ring.radius * tilt;
            if z_min > top + margin {
                // Side rings only climb: once one clears the fixture, the rest do too.
                if ring_index >= self.side_start && axis.z > 0.0 {
                    break;
                }
                continue;
            }
            // A ring whose circle fits in a ball clear of the fixture (a face ring over the hole).
            let footprint = self.surface.arcs[ring.arcs.start].footprint;
            let centre = Point3::from(p + axis * ring.height);
            if fixture.distance_bound(&centre) > ring.radius + fixture.margin(footprint) + margin {
                continue;
            }
            for arc_index in ring.arcs.clone() {
                let arc = &self.surface.arcs[arc_index];
                let c = p + mat_vec(rm, &arc.centre.coords);
                if c.z - arc.radius > top + margin
                    || fixture.distance_bound(&Point3::from(c))
                        > arc.radius + fixture.margin(arc.footprint) + margin
                {
                    continue;
                }
                for index in arc.samples.clone() {
                    let s = &self.surface.samples[index];
                    let x = Point3::from(p + mat_vec(rm, &s.position.coords));
                    if x.z < top + margin
                        && fixture.distance_bound(&x) <= fixture.margin(s.footprint) + margin
                    {
                        list.surface.push(index as u32);
                    }
                }
            }
        }

        let rt = rm.transpose();
        let clear = self.clear_radius2.sqrt() + margin;
        let mut far: f64 = 0.0;
        for arc in &self.edge_arcs {
            let offset = arc.centre.coords - p;
            far = far.max(offset.norm() + arc.radius);
            if self
                .shape
                .distance_bound(&Point3::from(mat_vec(&rt, &offset)))
                > arc.radius + margin
            {
                continue;
            }
            for e in arc.samples.clone() {
                let edge = &self.edges[e];
                let x = Point3::from(mat_vec(&rt, &(edge.position.coords - p)));
                if x.z > -edge.radius - margin
                    && x.x * x.x + x.y * x.y < clear * clear
                    && self.shape.distance_bound(&x) < edge.radius + margin
                {
                    list.edges.push(e as u32);
                }
            }
        }
        list.far = far;
        #[cfg(target_arch = "x86_64")]
        if self.avx2.is_some() {
            let (samples, sticks) = (&self.surface.samples, &self.sticks);
            list.surface_quads.extend(
                list.surface
                    .chunks(LANES)
                    .map(|chunk| SurfaceQuad::new(samples, sticks, chunk)),
            );
            let (edges, offset) = (&self.edges, samples.len());
            list.edge_quads.extend(
                list.edges
                    .chunks(LANES)
                    .map(|chunk| EdgeQuad::new(edges, sticks, offset, chunk)),
            );
        }
    }

    /// Writes the stick states the wide build keeps in the candidates' quads back to the
    /// model's, and empties the quads.
    #[cfg(target_arch = "x86_64")]
    fn put_back_sticks(&mut self) {
        let list = &mut self.candidates;
        for quad in list.surface_quads.drain(..) {
            quad.sticks.put_back(&mut self.sticks, quad.index, quad.len);
        }
        let offset = self.surface.samples.len();
        for quad in list.edge_quads.drain(..) {
            let index = quad.index.map(|i| offset + i);
            quad.sticks.put_back(&mut self.sticks, index, quad.len);
        }
    }

    /// Every sample's stick state as it stands (surface samples, then edge samples): the
    /// model's, with those the wide build holds in its quads put back.
    #[cfg(test)]
    fn stick_states(&self) -> Vec<Stick> {
        #[cfg(target_arch = "x86_64")]
        {
            let mut model = self.clone();
            model.put_back_sticks();
            model.sticks
        }
        #[cfg(not(target_arch = "x86_64"))]
        self.sticks.clone()
    }
}

/// Adds one sample at step `step`: its stick state (Coulomb coefficient `friction`), its wrench
/// about O and its stiffness.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn add<const ENERGY: bool>(
    sums: &mut Sums,
    stick: &mut Stick,
    step: u64,
    friction: f64,
    r: Vector3<f64>,
    n: Vector3<f64>,
    vi: Vector3<f64>,
    law: NormalLaw,
    h_prev: f64,
) {
    // Damping can pull a separating sample's force below zero: it then carries nothing.
    let (f_n, f_lin, k_n) = if law.f_lin > 0.0 || law.f_n == 0.0 {
        (law.f_n.max(0.0), law.f_lin, law.k_n)
    } else {
        (0.0, 0.0, 0.0)
    };
    let k_t = law.k_t;
    // The stick state lives in the tangent plane of the current normal; a sample that was not
    // in contact on the previous step starts unstrained.
    let mut u = if stick.last_contact + 1 == step {
        stick.anchor + vi * h_prev
    } else {
        Vector3::zeros()
    };
    u -= n * n.dot(&u);
    let mut f_t = -k_t * u;
    let limit = friction * f_n;
    let sticking = k_t > 0.0 && f_t.norm_squared() <= limit * limit;
    if !sticking {
        let norm = f_t.norm();
        f_t = if norm > 0.0 {
            f_t * (limit / norm)
        } else {
            Vector3::zeros()
        };
        u = if k_t > 0.0 {
            -f_t / k_t
        } else {
            Vector3::zeros()
        };
    }
    stick.anchor = u;
    stick.last_contact = step;
    let f = n * f_n + f_t;
    let m = r.cross(&f);
    sums.wrench += Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z);
    if f_lin != f_n {
        // What the linear model adds: the pull of a closing gap.
        let fl = n * (f_lin - f_n);
        let ml = r.cross(&fl);
        sums.speculative += Vector6::new(fl.x, fl.y, fl.z, ml.x, ml.y, ml.z);
    }
    if ENERGY {
        sums.energy += law.energy + 0.5 * k_t * u.norm_squared();
    }

    // Stiffness Jᵀ (k_n n nᵀ + w_t (I - n nᵀ)) J with J = [I, -[r]×]: a rank-one term along
    // g = [n; r × n] plus w_t Jᵀ J, kept as sums of w_t, w_t r and w_t r rᵀ. The tangential
    // stiffness stays in whether the sample sticks or slips: dropping it on slip lets the step
    // overshoot and the next one stick again, a two-cycle chatter of the lateral force.
    let w_t = k_t;
    let rn = r.cross(&n);
    let g = [n.x, n.y, n.z, rn.x, rn.y, rn.z];
    let weight = k_n - w_t;
    if n.x == 0.0 && n.y == 0.0 {
        // A horizontal face (most contacts): g = [0, 0, n_z, r_y n_z, -r_x n_z, 0].
        for (k, (i, j)) in [(2, 2), (3, 2), (3, 3), (4, 2), (4, 3), (4, 4)]
            .into_iter()
            .enumerate()
        {
            sums.lower[LOWER_ZXY[k]] += weight * g[i] * g[j];
        }
    } else {
        let mut k = 0;
        for i in 0..6 {
            let wi = weight * g[i];
            for gj in &g[..=i] {
                sums.lower[k] += wi * gj;
                k += 1;
            }
        }
    }
    if w_t > 0.0 {
        sums.s0 += w_t;
        sums.s1 += r * w_t;
        for (acc, x) in sums.s2.iter_mut().zip([
            r.x * r.x,
            r.y * r.x,
            r.y * r.y,
            r.z * r.x,
            r.z * r.y,
            r.z * r.z,
        ]) {
            *acc += x * w_t;
        }
    }
    sums.active += 1;
}

/// The sums of one evaluation in the wide build, lane by lane: lane l holds the terms of the
/// samples that took lane l of their group of four. Added up lane after lane at the end, they are
/// [`Sums`] in another order of addition, so the wide build's totals may differ from the scalar
/// build's in their last bits.
#[cfg(target_arch = "x86_64")]
struct LaneSums {
    wrench: [F4; 6],
    speculative: [F4; 6],
    lower: [F4; 21],
    s0: F4,
    s1: [F4; 3],
    s2: [F4; 6],
    energy: F4,
    active: usize,
}

#[cfg(target_arch = "x86_64")]
impl LaneSums {
    #[inline(always)]
    fn new(avx2: Avx2) -> Self {
        let zero = avx2.splat(0.0);
        Self {
            wrench: [zero; 6],
            speculative: [zero; 6],
            lower: [zero; 21],
            s0: zero,
            s1: [zero; 3],
            s2: [zero; 6],
            energy: zero,
            active: 0,
        }
    }

    /// Each sum's lanes added in lane order.
    #[inline(always)]
    fn total(&self) -> Sums {
        let six = |a: &[F4; 6]| Vector6::from_fn(|i, _| a[i].sum());
        Sums {
            wrench: six(&self.wrench),
            speculative: six(&self.speculative),
            lower: self.lower.map(F4::sum),
            s0: self.s0.sum(),
            s1: Vector3::from_fn(|i, _| self.s1[i].sum()),
            s2: self.s2.map(F4::sum),
            energy: self.energy.sum(),
            active: self.active,
        }
    }
}

/// Four samples' normal laws ([`NormalLaw`]), one a lane.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
struct LawLanes {
    f_n: F4,
    f_lin: F4,
    k_n: F4,
    k_t: F4,
    energy: F4,
}

/// What four samples bring to the sums, one a lane: lever arms r from O, contact normals n and
/// contact point velocities (W, m, 1, m/s), and normal laws.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
struct Terms {
    r: V4,
    n: V4,
    vi: V4,
    law: LawLanes,
}

/// A quad of candidates that touch or may in the step, with what they bring to the sums: the
/// first pass of the wide build finds them, the second adds them up.
#[cfg(target_arch = "x86_64")]
#[derive(Debug, Clone, Copy)]
struct Touching {
    /// Index of the quad among the surface's quads, or among the edges' after the surface's.
    quad: usize,
    /// Lanes whose samples bring anything (bit l for lane l).
    live: u32,
    terms: Terms,
}

/// [`add`] for the samples of the lanes whose bits are set in `live` (the others bring nothing and
/// keep their stick states), whose stick states are `sticks`. Each stick state gets the scalar
/// operations in their order, so it holds the scalar build's bits; the sums are added lane by
/// lane.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn add_lanes<const ENERGY: bool>(
    sums: &mut LaneSums,
    sticks: &mut StickLanes,
    live: u32,
    step: u64,
    friction: f64,
    terms: &Terms,
    h_prev: f64,
) {
    if live == 0 {
        return;
    }
    let Terms { r, n, vi, law } = terms;
    let avx2 = law.f_n.avx2();
    let zero = avx2.splat(0.0);
    let on = avx2.mask(live);
    // The lanes left out carry zero normals and laws, so every term they bring is zero (their
    // normals may be NaN where the query found no face).
    let none = V4 {
        x: zero,
        y: zero,
        z: zero,
    };
    let n = V4::select(on, n, &none);
    let kept = on.and(law.f_lin.gt(zero).or(law.f_n.equals(zero)));
    let f_n = F4::select(kept, law.f_n.max(zero), zero);
    let f_lin = F4::select(kept, law.f_lin, zero);
    let k_n = F4::select(kept, law.k_n, zero);
    let k_t = F4::select(on, law.k_t, zero);

    let carried = on.and(avx2.equal_u64(sticks.last_contact, step - 1));
    let anchor = V4::load(avx2, &sticks.anchor);
    let moved = vi.scale(avx2.splat(h_prev));
    let carried_u = V4 {
        x: anchor.x + moved.x,
        y: anchor.y + moved.y,
        z: anchor.z + moved.z,
    };
    let u = V4::select(carried, &carried_u, &none);
    let normal_part = n.scale(n.dot(&u));
    let u = V4 {
        x: u.x - normal_part.x,
        y: u.y - normal_part.y,
        z: u.z - normal_part.z,
    };
    let f_t = u.scale(-k_t);
    let limit = f_n * friction;
    let squared = f_t.dot(&f_t);
    let sliding = k_t.gt(zero).and(squared.le(limit * limit)).not();
    let (f_t, u) = if sliding.and(on).any() {
        let norm = squared.sqrt();
        let scale = limit / norm;
        let moving = norm.gt(zero);
        let slip = V4::select(moving, &f_t.scale(scale), &none);
        let give = V4 {
            x: -slip.x / k_t,
            y: -slip.y / k_t,
            z: -slip.z / k_t,
        };
        let give = V4::select(k_t.gt(zero), &give, &none);
        (
            V4::select(sliding, &slip, &f_t),
            V4::select(sliding, &give, &u),
        )
    } else {
        (f_t, u)
    };
    let held = V4::select(on, &u, &anchor);
    sticks.anchor = [held.x.to_array(), held.y.to_array(), held.z.to_array()];
    for (l, last) in sticks.last_contact.iter_mut().enumerate() {
        if live & (1 << l) != 0 {
            *last = step;
        }
    }

    let pressing = n.scale(f_n);
    let f = V4 {
        x: pressing.x + f_t.x,
        y: pressing.y + f_t.y,
        z: pressing.z + f_t.z,
    };
    let m = r.cross(&f);
    for (acc, term) in sums.wrench.iter_mut().zip([f.x, f.y, f.z, m.x, m.y, m.z]) {
        *acc = *acc + term;
    }
    if f_lin.equals(f_n).not().any() {
        let fl = n.scale(f_lin - f_n);
        let ml = r.cross(&fl);
        for (acc, term) in sums
            .speculative
            .iter_mut()
            .zip([fl.x, fl.y, fl.z, ml.x, ml.y, ml.z])
        {
            *acc = *acc + term;
        }
    }
    if ENERGY {
        let energy = F4::select(on, law.energy, zero);
        sums.energy = sums.energy + (energy + k_t * 0.5 * u.dot(&u));
    }

    let rn = r.cross(&n);
    let g = [n.x, n.y, n.z, rn.x, rn.y, rn.z];
    let weight = k_n - k_t;
    if n.x.equals(zero).and(n.y.equals(zero)).bits() == (1 << LANES) - 1 {
        // Horizontal faces only (most contacts): g = [0, 0, n_z, r_y n_z, -r_x n_z, 0].
        for (k, (i, j)) in [(2, 2), (3, 2), (3, 3), (4, 2), (4, 3), (4, 4)]
            .into_iter()
            .enumerate()
        {
            let acc = &mut sums.lower[LOWER_ZXY[k]];
            *acc = *acc + weight * g[i] * g[j];
        }
    } else {
        let mut k = 0;
        for i in 0..6 {
            let wi = weight * g[i];
            for gj in &g[..=i] {
                sums.lower[k] = sums.lower[k] + wi * *gj;
                k += 1;
            }
        }
    }
    sums.s0 = sums.s0 + k_t;
    for (acc, x) in sums.s1.iter_mut().zip([r.x, r.y, r.z]) {
        *acc = *acc + x * k_t;
    }
    for (acc, x) in sums.s2.iter_mut().zip([
        r.x * r.x,
        r.y * r.x,
        r.y * r.y,
        r.z * r.x,
        r.z * r.y,
        r.z * r.z,
    ]) {
        *acc = *acc + x * k_t;
    }
    sums.active += live.count_ones() as usize;
}

/// M v for a 3x3 matrix, written out: the hot loops' transforms compile to straight-line code.
#[inline(always)]
fn mat_vec(m: &Matrix3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(
        m.m11 * v.x + m.m12 * v.y + m.m13 * v.z,
        m.m21 * v.x + m.m22 * v.y + m.m23 * v.z,
        m.m31 * v.x + m.m32 * v.y + m.m33 * v.z,
    )
}

/// Positions of the (z, rx, ry) block's lower-triangle entries (2,2), (3,2), (3,3), (4,2), (4,3),
/// (4,4) in the row-major packed lower triangle of a 6x6 matrix.
const LOWER_ZXY: [usize; 6] = [5, 8, 9, 12, 13, 14];

#[cfg(test)]
mod tests {
    use nalgebra::{Rotation3, Vector2, Vector3, Vector6};

    use super::{ContactLoad, ContactModel};
    use crate::TestBedConfig;
    use crate::fixture::{Fixture, HolePlate};
    use crate::peg::{PegShape, PegSurface};
    use crate::testbed::EDGE_SPACING;

    /// Waypoints of O (m) and of the tilt about x and y (rad): down onto the top face across the
    /// hole's edge, tilted, slid over the edge and into the hole, pressed on its wall, twisted,
    /// and lifted out.
    const PATH: [[f64; 5]; 8] = [
        [0.0009, 0.0003, 0.0004, 0.0, 0.0],
        [0.0009, 0.0003, -0.000_02, 0.0, 0.0],
        [0.0009, 0.0003, -0.000_03, 0.0, 0.03],
        [0.0006, -0.0002, -0.000_01, 0.02, 0.03],
        [0.0003, -0.0001, -0.0015, 0.01, -0.01],
        [0.000_52, 0.0001, -0.004, -0.005, 0.0],
        [0.000_52, 0.0001, -0.004, -0.01, 0.01],
        [0.0008, 0.0004, 0.0006, 0.0, 0.0],
    ];

    /// The two builds' loads agree to rounding: the same samples in contact, and each entry of
    /// the wrenches and matrices within 1e-12 of the largest of its quantity (the wide build adds
    /// the same terms in another order).
    fn assert_close(a: &ContactLoad, b: &ContactLoad, ea: f64, eb: f64, context: &str) {
        assert_eq!(a.active, b.active, "{context}");
        let near = |x: &[f64], y: &[f64], what: &str| {
            let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (u, v) in x.iter().zip(y) {
                assert!(
                    (u - v).abs() <= 1e-12 * scale,
                    "{what}: {u} against {v} (scale {scale}), {context}"
                );
            }
        };
        near(a.wrench.as_slice(), b.wrench.as_slice(), "wrench");
        near(
            a.solver_wrench.as_slice(),
            b.solver_wrench.as_slice(),
            "solver wrench",
        );
        near(
            a.step_matrix.as_slice(),
            b.step_matrix.as_slice(),
            "step matrix",
        );
        near(
            a.stiffness_velocity.as_slice(),
            b.stiffness_velocity.as_slice(),
            "K v",
        );
        near(&[ea], &[eb], "energy");
    }

    /// The list of candidates changes how many samples are tested, never the answer: along a
    /// path through every kind of contact, keeping it gives the loads of gathering it afresh at
    /// every step, bit for bit in the scalar build, and to rounding in the wide one (four samples
    /// at a time, where the processor has AVX2), whose sums add the terms in an order the list
    /// decides. The wide build's loads are the scalar build's to rounding, energy included, and
    /// its stick states are the scalar build's bit for bit.
    #[test]
    fn the_candidate_list_gives_the_full_pass() {
        for chamfer in [0.0, 0.0004] {
            let mut cfg = TestBedConfig::default();
            cfg.hole.chamfer = chamfer;
            let plate = HolePlate::new(&cfg.hole, Vector2::zeros());
            let res = cfg.contact.resolution;
            let model = ContactModel::new(
                PegSurface::new(&cfg.peg, res),
                PegShape::new(&cfg.peg),
                plate.edges(EDGE_SPACING * res),
                cfg.contact,
            );
            let (mut kept, mut fresh) = (model.clone(), model.clone());
            // The scalar build, whatever the processor.
            let (mut narrow, mut narrow_fresh) = (model.clone(), model);
            #[cfg(target_arch = "x86_64")]
            {
                narrow.avx2 = None;
                narrow_fresh.avx2 = None;
            }
            let h = cfg.timing.dt;
            let (mut gathers, mut steps, mut touching, mut edged) = (0, 0, 0, 0);
            // A chamfer widens the opening: the peg meets the top face farther out.
            let path = PATH.map(|[x, y, z, rx, ry]| {
                let x = if z > -1e-4 { x + chamfer } else { x };
                [x, y, z, rx, ry]
            });
            for leg in path.windows(2) {
                let (a, b) = (leg[0], leg[1]);
                let d = Vector3::new(b[0] - a[0], b[1] - a[1], b[2] - a[2]);
                // About 5 µm a step, as a peg moving at a few mm/s.
                let n = ((d.norm() / 5e-6).ceil() as usize).max(100);
                let v = d / (n as f64 * h);
                let w = Vector3::new(b[3] - a[3], b[4] - a[4], 0.0) / (n as f64 * h);
                for i in 0..n {
                    let t = i as f64 / n as f64;
                    let q: [f64; 5] = std::array::from_fn(|j| a[j] + t * (b[j] - a[j]));
                    let p = Vector3::new(q[0], q[1], q[2]);
                    let rot = Rotation3::from_euler_angles(q[3], q[4], 0.0);
                    let context = format!("chamfer {chamfer}, step {steps}");
                    fresh.candidates.last = None;
                    narrow_fresh.candidates.last = None;
                    let (one, e1) = kept.evaluate_with_energy(&plate, &p, &rot, &v, &w, h);
                    let (two, e2) = fresh.evaluate_with_energy(&plate, &p, &rot, &v, &w, h);
                    let (three, e3) = narrow.evaluate_with_energy(&plate, &p, &rot, &v, &w, h);
                    let four = narrow_fresh.evaluate(&plate, &p, &rot, &v, &w, h);
                    assert_eq!(three, four, "scalar build: {context}");
                    assert_close(&one, &two, e1, e2, &format!("wide build: {context}"));
                    assert_close(&one, &three, e1, e3, &format!("wide and scalar: {context}"));
                    let (wide_sticks, narrow_sticks) = (kept.stick_states(), narrow.stick_states());
                    for (a, b) in narrow_sticks.iter().zip(&wide_sticks) {
                        assert_eq!(a.last_contact, b.last_contact, "{context}");
                        assert_eq!(a.anchor, b.anchor, "stick state, {context}");
                    }
                    gathers += usize::from(kept.candidates.travel == 0.0);
                    touching += usize::from(one.active > 0);
                    let edges = &wide_sticks[kept.surface.samples.len()..];
                    edged += usize::from(edges.iter().any(|s| s.last_contact == kept.step));
                    steps += 1;
                }
            }
            assert!(
                touching > steps / 3,
                "{touching} of {steps} steps in contact"
            );
            // The fixture's edges too, in both builds.
            assert!(edged > steps / 10, "{edged} of {steps} steps on an edge");
            assert!(
                gathers * 10 < steps,
                "the list was gathered {gathers} times in {steps} steps"
            );
        }
    }

    /// The energy is left out of the control cycle's evaluations, nothing else: with it, the loads
    /// are the same bit for bit; and pressed flat and straight onto the top face by δ, the
    /// springs store ½ δ F_z (each carries k δ and stores ½ k δ²).
    #[test]
    fn the_energy_is_half_the_depth_times_the_force_and_changes_nothing() {
        let cfg = TestBedConfig::default();
        let plate = HolePlate::new(&cfg.hole, Vector2::zeros());
        let res = cfg.contact.resolution;
        let model = ContactModel::new(
            PegSurface::new(&cfg.peg, res),
            PegShape::new(&cfg.peg),
            plate.edges(EDGE_SPACING * res),
            cfg.contact,
        );
        let h = cfg.timing.dt;
        let (rest, rot) = (Vector3::zeros(), Rotation3::identity());
        for depth in [1e-6, 5e-6, 2e-5] {
            let (mut plain, mut with) = (model.clone(), model.clone());
            let p = Vector3::new(0.02, 0.0, -depth);
            let load = plain.evaluate(&plate, &p, &rot, &rest, &rest, h);
            let (same, energy) = with.evaluate_with_energy(&plate, &p, &rot, &rest, &rest, h);
            assert_eq!(load, same);
            assert!(load.active > 10 && load.wrench[2] > 0.0, "{load:?}");
            let expected = 0.5 * depth * load.wrench[2];
            assert!(
                (energy - expected).abs() <= 1e-9 * expected,
                "depth {depth}: {energy} J against {expected} J"
            );
        }
        // Along the path through every kind of contact, stick springs included.
        let (mut plain, mut with) = (model.clone(), model);
        let mut stored = 0;
        for leg in PATH.windows(2) {
            let (a, b) = (leg[0], leg[1]);
            for i in 0..200 {
                let t = f64::from(i) / 200.0;
                let q: [f64; 5] = std::array::from_fn(|j| a[j] + t * (b[j] - a[j]));
                let p = Vector3::new(q[0], q[1], q[2]);
                let rot = Rotation3::from_euler_angles(q[3], q[4], 0.0);
                let v = Vector3::new(b[0] - a[0], b[1] - a[1], b[2] - a[2]) / (200.0 * h);
                let load = plain.evaluate(&plate, &p, &rot, &v, &rest, h);
                let (same, energy) = with.evaluate_with_energy(&plate, &p, &rot, &v, &rest, h);
                assert_eq!(load, same);
                assert!(energy >= 0.0 && (energy > 0.0) == (load.wrench != Vector6::zeros()));
                stored += usize::from(energy > 0.0);
            }
        }
        assert!(stored > 200, "energy stored on {stored} steps");
    }
}
