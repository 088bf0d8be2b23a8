//! Anthropometric fiducial points on an aligned scan (section 2.4 of the paper).
//!
//! The scan arrives in template space (aligned, metres, Z up, face toward -Y), so each of the
//! template's fiducials says where to look: a sphere around it. Within its sphere each point is
//! found by what defines it anatomically, from the surface's geometry and curvature:
//!
//! - the nose tip first, by the paper's two spheres: the most anterior point within half the
//!   distance from the template's nose tip to the template's centroid, then, within a sphere
//!   five times smaller around it, the most anterior point whose surface is a cap;
//! - "most prominent" points (glabella, lips, chin, alae) as the extreme of the convex surface
//!   along their direction (forward, or sideways for the alae);
//! - "deepest" midline points (nasion, stomion, sublabiale) as the most posterior point of
//!   the midline profile;
//! - corners and junctions (eye corners, mouth corners, subnasale) as the most concave point
//!   (lowest mean curvature, smoothed over the 1-ring against scanner noise).
//!
//! Except for the nose tip, "the most ..." is not one vertex but a soft extreme ([`soft`]):
//! the area-weighted mean of the candidates, each weighing exponentially more the better it
//! scores, with the sphere's and the midline band's edges faded rather than cut. A hard pick
//! jumped between vertices millimetres apart that scored nearly alike: re-rounding the ICT
//! head (x1000, or 1e-7 relative noise) moved the nasion 6 mm and a mouth corner 3.8 mm, and
//! the next round's spheres, placed by those, moved the rest. A midline point's soft
//! extreme is then taken onto the midline plane: the rule says its height and depth, the
//! midline its side.
//!
//! Below the nose the spheres of the lips, the chin and the mouth corners are placed by the
//! face's midline profile ([`profile`]) when it shows the chain of those features from the
//! subnasale down: an open jaw moves them a centimetre or more from where the template's pose
//! puts them.
//!
//! A fiducial whose sphere holds too little of the scan (a hole, a cut-off chin) is reported
//! as not found, with zero confidence, and later stages leave it out.

mod peak;
mod profile;
mod soft;

use glam::{DQuat, Vec3};

use crate::align::Similarity;
use crate::curvature::Curvature;
use crate::surface::Surface;
use crate::template::{SurfacePoint, Template};

use self::profile::LowerMidline;
use self::soft::Weighted;

/// Template-space directions: the face looks toward -Y, Z is up, +X is the actor's left.
const FORWARD: Vec3 = Vec3::NEG_Y;
const UP: Vec3 = Vec3::Z;
const LEFT: Vec3 = Vec3::X;

/// Where the template's face is on the scan: the template's fiducials carried by `guess` give
/// the sphere centres, its rotation turns the directions, its scale the radii. The first
/// search uses the alignment alone (the identity); later ones the similarity fitted to the
/// fiducials found before, which corrects a few degrees of pitch that move "most anterior"
/// points along the nose and chin.
struct Frame {
    guess: Similarity,
    /// The midline plane: a point on it and its unit normal (toward the actor's left).
    midline_point: Vec3,
    midline_normal: Vec3,
}

impl Frame {
    fn direction(&self, template_direction: Vec3) -> Vec3 {
        (self.guess.rotation.as_quat() * template_direction).normalize()
    }

    fn centre(&self, template_point: Vec3) -> Vec3 {
        self.guess.apply(template_point)
    }

    fn radius(&self, template_radius: f32) -> f32 {
        template_radius * self.guess.scale as f32
    }

    /// Signed distance from the midline plane (positive toward the actor's left).
    fn across_midline(&self, p: Vec3) -> f32 {
        (p - self.midline_point).dot(self.midline_normal)
    }

    fn off_midline(&self, p: Vec3) -> f32 {
        self.across_midline(p).abs()
    }

    /// `p` moved straight across onto the midline plane.
    fn onto_midline_plane(&self, p: Vec3) -> Vec3 {
        p - self.midline_normal * self.across_midline(p)
    }
}

/// How one fiducial is recognised within its search sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Rule {
    /// The nose tip, by the paper's two-sphere search.
    NoseTip,
    /// The farthest convex point along a direction; with `facing`, among the points whose
    /// surface faces that way (the ala's side wall, not the cheek beyond it).
    Prominent {
        direction: Vec3,
        midline: bool,
        facing: bool,
    },
    /// The most posterior point of the midline profile.
    Deepest,
    /// A corner or junction, by its concavity (lowest mean curvature): see [`Pick`].
    Concave { midline: bool, pick: Pick },
}

/// Which of its concave points a [`Rule::Concave`] takes.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Pick {
    /// Among the most concave points (the [`CONCAVE_SHARE`]), the one farthest toward a side,
    /// when the definition names one: the mouth corner is the fissure's most lateral point,
    /// the subnasale the top of the lip's junction with the columella.
    Farthest(Toward),
    /// The most concave point, leaning toward a side: a candidate weighs e times more for each
    /// `softness` it lies farther that way, as it does for each [`CONCAVITY_SOFTNESS`] share
    /// of the sphere's spread of concavity it is more concave.
    MostConcave(Toward),
}

impl Pick {
    fn toward(self) -> Toward {
        match self {
            Pick::Farthest(toward) | Pick::MostConcave(toward) => toward,
        }
    }
}

/// The side a [`Rule::Concave`] point lies toward, and how strongly: `softness` is how much
/// farther out (template metres) a candidate must lie to weigh e times more.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Toward {
    direction: Vec3,
    softness: f32,
}

/// The rule and the search radius (metres) of a fiducial, by name. Radii are about half the
/// distance to the nearest other fiducial the rule could confuse it with.
fn rule_of(name: &str) -> Option<(Rule, f32)> {
    let forward = |midline| Rule::Prominent {
        direction: FORWARD,
        midline,
        facing: false,
    };
    // The alare is the most lateral point of the ala's sideways-facing wall (as on the
    // template): farther out, the cheek beside the nose is convex too and lies farther out
    // still, and without the facing test the point landed on it, 6 mm lateral and 3 mm behind
    // the template's own alare on a scan of the template itself (bench/accuracy/bias.py).
    let sideways = |direction| Rule::Prominent {
        direction,
        midline: false,
        facing: true,
    };
    let concave = |midline, pick| Rule::Concave { midline, pick };
    let farthest_toward = |direction, softness| {
        Pick::Farthest(Toward {
            direction,
            softness,
        })
    };
    // The inner eye corner leans toward the midline, gently: the most concave point alone
    // sat 3 mm lateral of the canthus, on the lid's fold over the eyeball (on ICT faces and
    // on scans of the template itself; bench/accuracy/bias.py), and the most medial of the
    // most concave points (the mouth corner's softness) on the nose's side wall. Synthetic
    // headline 4.63 -> 4.44% (points 39/42 6.0/5.6 -> 4.6/4.7%); 4 and 10 mm gave 4.45 and
    // 4.48%. It leans down as much as medially: the canthus is the fissure's lower medial
    // end, and the concave hollow above it, between the nose's bridge and the upper lid,
    // held the point 1.5-1.9 mm above the canthus on ICT faces (and 2.5 mm on james's left
    // eye). Synthetic headline 3.69 -> 3.62% (points 39/42 4.44/4.56 -> 4.34/4.05%), 4.09 ->
    // 3.90% on 24 scans of other identities (seed 1, actors 20-27); james 3.96 -> 3.99% (its
    // inner corners 2.53/5.13 -> 2.16/4.94%, its lids warped down with them). Leaning half
    // as much down gave 3.61% on the first 30 synthetic scans, twice as much 3.65%, against
    // 3.60%.
    let medially_down =
        |medial: Vec3| farthest_toward((medial - UP).normalize(), CANTHUS_SIDE_SOFTNESS);
    let farthest = |direction| farthest_toward(direction, SIDE_SOFTNESS);
    Some(match name {
        "prn" => (Rule::NoseTip, 0.0),
        "g" => (forward(true), 0.012),
        "ls" | "li" => (forward(true), 0.006),
        "pg" => (forward(true), 0.010),
        "me" => (
            Rule::Prominent {
                direction: (FORWARD - 2.0 * UP).normalize(),
                midline: true,
                facing: false,
            },
            0.010,
        ),
        "al_L" => (sideways(LEFT), 0.008),
        "al_R" => (sideways(-LEFT), 0.008),
        "n" => (Rule::Deepest, 0.012),
        "sto" => (Rule::Deepest, 0.005),
        "sl" => (Rule::Deepest, 0.007),
        "sn" => (
            concave(true, farthest_toward(UP, SUBNASALE_SOFTNESS)),
            0.006,
        ),
        "en_L" => (concave(false, medially_down(-LEFT)), 0.009),
        "en_R" => (concave(false, medially_down(LEFT)), 0.009),
        // The outer eye corner is the most concave point, leaning down. The upper lid's crease
        // above it is concave too, and at times more so: on 7 of 60 synthetic scans (actors
        // 0-9 of seeds 0 and 1) an outer corner was found 7-13 mm off, most of them 5-10 mm
        // up, on the crease. Leaning down by one e-fold per 2 mm (against the concavity's
        // own, 5% of its spread): synthetic headline 3.284 -> 3.227% (points 36/45 2.77/2.66
        // -> 2.67/2.53 mm), 3.467 -> 3.404% on 30 scans of other identities (seed 1; points
        // 36/45 3.59/2.77 -> 3.03/2.84 mm), james unchanged. One e-fold per 4 or 8 mm:
        // 3.242 / 3.264% and 3.410 / 3.467%; per 1 mm 3.213 / 3.369%, the eye corners as at
        // 2 mm. Among the most concave, farthest down (the inner corner's pick, 6 mm): the
        // lower lid's fold took the point, 3.52% (james 4.37%); the lean toward the temple
        // instead, 4.17%; a Gaussian prior about the sphere's centre (3 or 4.5 mm): 3.245 /
        // 3.264%, other identities 3.52 / 3.49%.
        "ex_L" | "ex_R" => (
            concave(
                false,
                Pick::MostConcave(Toward {
                    direction: -UP,
                    softness: EXOCANTHION_DOWN_SOFTNESS,
                }),
            ),
            0.009,
        ),
        // A smile widens the mouth past an 8 mm sphere's reach (its corners were found 3 mm
        // medial); 10 mm: synthetic headline 4.44 -> 4.23% (mild smile 4.71 -> 4.27%),
        // james 4.32 -> 4.34%; 12 mm reached the cheek (4.38%, james 4.77%).
        // On a mouth narrower than the template's the sphere still reaches the cheek's fold
        // (corners 8-13 mm off on 3 of 30 ICT scans). Tracing the slit from the stomion,
        // station by station along its most concave point, and searching a 3-5 mm sphere
        // where its concavity faded, fixed those but overshot along folds that continue the
        // slit and stopped short on noise elsewhere: headline 3.42 -> 4.14% on 30 scans.
        // Counting only the concave valley joined by mesh edges to the sphere's most medial
        // concave vertex fixed them too (3.42 -> 3.35%, other identities 3.62 -> 3.58%), but
        // the valley broke up short of the corner on others: 3.45 -> 3.46% on all 60.
        "ch_L" => (concave(false, farthest(LEFT)), 0.010),
        "ch_R" => (concave(false, farthest(-LEFT)), 0.010),
        _ => return None,
    })
}

/// See [`Rule::Concave`].
const CONCAVE_SHARE: f32 = 0.1;

/// "Faces that way" for [`Rule::Prominent`] with `facing`: the normal within about 45
/// degrees of the direction (its cosine above this), with the gate's softness below. The
/// gate must be sharp: a point a few millimetres farther out gains several e-folds of
/// [`HEIGHT_SOFTNESS`], which a soft gate would not outweigh.
const FACING_MIN_COSINE: f32 = 0.7;
const FACING_SOFTNESS: f32 = 0.02;

/// How much farther along its direction (template metres) a candidate must lie to weigh e
/// times more: the softness of "the most anterior / posterior / lateral point" (see
/// [`soft`]). Half a millimetre: a few times the scanner's noise, much less than a feature.
const HEIGHT_SOFTNESS: f32 = 0.0005;

/// The softness of "convex" (mean curvature, 1 / template metres): a plane is half convex.
const CONVEX_SOFTNESS: f32 = 5.0;

/// The softness of "most concave", as a share of the sphere's own spread of concavity (its
/// median less its [`CONCAVE_SHARE`] quantile): curvature's scale depends on the scan's
/// resolution and noise, its spread scales with it.
const CONCAVITY_SOFTNESS: f32 = 0.05;

/// The softness of "among the most concave" (as a share of the same spread) when the rule
/// then goes toward a side: the few vertices of that share on a coarse scan must not be in or
/// out of it by a rounding.
const CONCAVE_SHARE_SOFTNESS: f32 = 0.15;

/// The softness (template metres) of "farthest toward a side" among the most concave points,
/// looser than [`HEIGHT_SOFTNESS`]: a vertex at the edge of the concave share, in or out by
/// a rounding, must not carry the point with it when it lies a few millimetres farther out.
const SIDE_SOFTNESS: f32 = 0.002;

/// The softness of the subnasale's "farthest up" among the most concave points: the
/// subnasale is the top of the lip's junction with the columella, a groove that turns into the
/// columella's underside within a millimetre. With the mouth corners' [`SIDE_SOFTNESS`] it
/// was found 1.4 mm below ICT's subnasale (and 1.9 mm below james's), the groove's lower
/// concave points outweighing its top. bench/accuracy's synthetic headline went 3.62 ->
/// 3.45% (point 33 1.92 -> 1.17 mm), james 3.99 -> 4.03% (its point 33 2.86 -> 2.08 mm, its
/// upper lip warped up with it); on 24 scans of other identities (seed 1, actors 20-27)
/// 3.90 -> 3.89% (point 33 1.72 -> 1.37 mm, the nostrils' 31 and 35 0.2 mm worse). On the
/// first 30 scans 1 and 0.3 mm gave 3.48 and 3.49% against 3.42%.
const SUBNASALE_SOFTNESS: f32 = 0.0005;

/// The softness of the outer eye corner's lean down (see [`rule_of`]).
const EXOCANTHION_DOWN_SOFTNESS: f32 = 0.002;

/// The softness of the inner eye corner's lean toward the midline (see [`rule_of`]).
const CANTHUS_SIDE_SOFTNESS: f32 = 0.006;

/// The outer share of a search sphere's radius (and of the midline band's half-width) over
/// which candidates fade out rather than drop out.
const EDGE_FADE: f32 = 0.25;

/// Half-width of the midline band (metres) for the midline rules. The point found is taken
/// onto the midline plane ([`Search::onto_midline`]), so the band only says how far to
/// either side the rule looks: 5 mm against 4 mm took bench/accuracy's synthetic headline
/// from 3.72 to 3.69% (6 mm 3.65%) with james at 3.96% (6 mm 3.97%); from 7 mm, james's
/// nasion dropped 2 mm onto the nose's bridge and its eye corners followed (5.53%).
const MIDLINE_BAND: f32 = 0.005;

/// A sphere holding fewer scan vertices than this does not define a point. Three span a
/// triangle, enough for a weighted mean (no vertex has to stand out from its neighbours); on
/// a coarse scan the glabella's midline band holds no more.
const MIN_VERTICES: usize = 3;

/// Below this fraction of the vertices a fully covered sphere would hold, the point is not
/// found (the sphere is mostly hole).
const MIN_COVERAGE: f32 = 0.2;

/// A fiducial as found on the scan.
#[derive(Clone, Debug, PartialEq)]
pub struct Found {
    pub name: String,
    /// Scan vertex it was found at, when found.
    pub vertex: Option<u32>,
    /// Its position in template space (the template's own point when not found).
    pub position: Vec3,
    /// 0 when not found; else how central the point is in its sphere and how well the
    /// sphere is covered by the scan.
    pub confidence: f32,
    /// Whether its sphere was placed by the midline profile below the nose (a lip or chin
    /// point where the jaw put it) rather than by the template's pose: such a point says
    /// nothing about the pose.
    pub placed_by_profile: bool,
}

/// What the search reads off the aligned scan.
pub struct AlignedScan<'a> {
    /// The scan's surface in template space.
    pub surface: &'a Surface<'a>,
    /// Vertex normals, outward whatever the scan's winding.
    pub normals: &'a [Vec3],
    /// Curvature per vertex, signed for the outward normals.
    pub curvature: &'a [Curvature],
    /// Mean edge length (template units): how many vertices a covered sphere holds.
    pub spacing: f32,
}

impl AlignedScan<'_> {
    /// The share of the vertices that a surface patch of `area` would hold if the scan
    /// covered it, that `count` is (capped at 1).
    fn coverage(&self, count: usize, area: f32) -> f32 {
        // A regular triangulation has one vertex per sqrt(3)/2 e^2 of area.
        let expected = area / (0.866 * self.spacing * self.spacing);
        (count as f32 / expected.max(1.0)).min(1.0)
    }
}

/// Finds every fiducial of the template that has a rule (the others are skipped), in
/// spheres placed by `guess` (template space -> the aligned scan; the identity at first).
pub fn find(scan: &AlignedScan, template: &Template, guess: &Similarity) -> Vec<Found> {
    let concavity = smoothed_mean_curvature(scan);
    let mut frame = Frame {
        guess: *guess,
        midline_point: guess.apply(Vec3::ZERO),
        midline_normal: (guess.rotation.as_quat() * LEFT).normalize(),
    };
    let nose_tip = template.fiducial("prn").map(|prn| {
        let tip = find_nose_tip(scan, template, &frame, prn.position);
        if tip.vertex.is_some() {
            // The nose tip is found from far off (its sphere is large); the other spheres are
            // small, so they follow it across the face (up, down, sideways) rather than stay
            // where the alignment put the template's. Not in depth: a longer nose says
            // nothing about where the eyes are.
            let forward = frame.direction(FORWARD);
            let offset = tip.position - frame.centre(prn.position);
            let shift = offset - forward * offset.dot(forward);
            frame.guess =
                Similarity::new(DQuat::IDENTITY, 1.0, shift.as_dvec3()).after(&frame.guess);
            frame.midline_point = tip.position;
        }
        tip
    });
    // The lips and the chin are found where the midline profile shows them, not where the
    // template has them: an open jaw moves them centimetres.
    let lower_midline = nose_tip
        .as_ref()
        .filter(|tip| tip.vertex.is_some())
        .map(|tip| LowerMidline::read(scan, &frame, template, tip.position));
    let search = |fiducial: &SurfacePoint, rule: Rule, radius: f32, centre: Vec3| {
        let placed = lower_midline
            .as_ref()
            .and_then(|midline| midline.place(&fiducial.name, centre, template, &frame));
        let mut centre = placed.unwrap_or(centre);
        if is_mouth_corner(&fiducial.name) {
            centre = held_near_surface(scan, &frame, centre);
        }
        let search = Search {
            scan,
            frame: &frame,
            centre,
            radius: frame.radius(radius),
        };
        let found = search.run(&fiducial.name, rule, &concavity);
        Found {
            placed_by_profile: placed.is_some(),
            ..found
        }
    };
    let rules: Vec<(&SurfacePoint, Rule, f32)> = template
        .fiducials
        .iter()
        .filter_map(|f| rule_of(&f.name).map(|(rule, radius)| (f, rule, radius)))
        .collect();
    let mut found: Vec<Option<Found>> = rules
        .iter()
        .map(|&(fiducial, rule, radius)| match rule {
            Rule::NoseTip => nose_tip.clone(),
            _ if placed_between(&fiducial.name).is_some() => None,
            _ => Some(search(
                fiducial,
                rule,
                radius,
                frame.centre(fiducial.position),
            )),
        })
        .collect();
    // A sphere placed between two other fiducials is searched once they are found.
    for (i, &(fiducial, rule, radius)) in rules.iter().enumerate() {
        if let Some((above, below)) = placed_between(&fiducial.name) {
            let named = |name: &str| found.iter().flatten().find(|f| f.name == name);
            let centre = between(&frame, template, fiducial, named(above), named(below));
            found[i] = Some(search(fiducial, rule, radius, centre));
        }
    }
    found.into_iter().flatten().collect()
}

/// The two fiducials, above and below, between which a fiducial's sphere is placed rather
/// than by the pose alone.
///
/// The upper lip (labrale superius) lies between the subnasale and the stomion: a smile or
/// an open jaw moves the stomion, and a face's lip is taller or shorter than the template's.
/// Placed at the template's share of the way from the one found to the other, in height
/// (rather than where the pose fitted to all the fiducials puts it), bench/accuracy's full
/// run went 3.28 -> 3.26% (points 17-67 4.56 -> 4.54%, the upper lip's 50-51 0.1 mm
/// closer), james 3.91 -> 3.87% (points 50 / 51 / 52 6.36 / 5.69 / 4.26 -> 5.85 / 4.51 /
/// 3.67 mm: below his nose the lip slopes back, and the most anterior point of a sphere
/// set too high was its top); 30 scans of other identities (`--seed 1`) did not move
/// (3.55%, points 17-67 4.29%).
fn placed_between(name: &str) -> Option<(&'static str, &'static str)> {
    (name == "ls").then_some(("sn", "sto"))
}

/// The sphere centre of `fiducial` between the found `above` and `below`: where the pose
/// puts the template's point, moved in height to the template's share of the way between
/// them. Where the pose puts it when either was not found.
fn between(
    frame: &Frame,
    template: &Template,
    fiducial: &SurfacePoint,
    above: Option<&Found>,
    below: Option<&Found>,
) -> Vec3 {
    let posed = frame.centre(fiducial.position);
    let found = |f: &&Found| f.vertex.is_some();
    let (Some(above), Some(below)) = (above.filter(found), below.filter(found)) else {
        return posed;
    };
    let (Some(top), Some(bottom)) = (
        template.fiducial(&above.name),
        template.fiducial(&below.name),
    ) else {
        return posed;
    };
    let height = |p: Vec3| p.dot(UP);
    let span = height(bottom.position) - height(top.position);
    if span.abs() <= f32::EPSILON {
        return posed;
    }
    let share = ((height(fiducial.position) - height(top.position)) / span).clamp(0.0, 1.0);
    let target = above.position.lerp(below.position, share);
    let up = frame.direction(UP);
    posed + up * (target - posed).dot(up)
}

fn is_mouth_corner(name: &str) -> bool {
    matches!(name, "ch_L" | "ch_R")
}

/// How far in front of the scan's surface (template metres, along the face's depth axis) a
/// mouth corner's sphere may be centred; see [`held_near_surface`].
const CORNER_SURFACE_GAP: f32 = 0.004;

/// The surface is looked for this far (template metres) along the depth axis, either way.
const CORNER_SURFACE_REACH: f32 = 0.02;

/// A mouth corner's sphere centre, moved back along the face's depth axis until it lies at
/// most [`CORNER_SURFACE_GAP`] in front of the scan's surface.
///
/// A smile draws the corners back: the template's corner, carried by the pose, then lies up
/// to 12 mm in front of the scan's, and a 10 mm sphere around it meets only the front of the
/// lips, so the corner was found 5-7 mm medial. Centred on the surface itself, the sphere
/// reaches past a closed mouth's corner onto the fold of the cheek (corners 2.5-4.5 mm
/// lateral on ICT jaw-open faces). Held 4 mm in front, bench/accuracy's synthetic headline
/// went 3.89 -> 3.80% (points 48/54 4.17/4.40 -> 3.74/4.22%), james unchanged; on the
/// surface it was 3.88% (james 4.30%), held 3 mm in front 3.81%.
fn held_near_surface(scan: &AlignedScan, frame: &Frame, centre: Vec3) -> Vec3 {
    let forward = frame.direction(FORWARD);
    let Some(hit) = scan
        .surface
        .line_hit(centre, forward, frame.radius(CORNER_SURFACE_REACH))
    else {
        return centre;
    };
    let gap = (centre - hit.position).dot(forward);
    let excess = gap - frame.radius(CORNER_SURFACE_GAP);
    if excess > 0.0 {
        centre - forward * excess
    } else {
        centre
    }
}

/// The paper's nose tip: the most anterior point in a sphere of half the distance from the
/// template's nose tip to the template's centroid, then the most anterior cap in a sphere
/// five times smaller around that.
fn find_nose_tip(scan: &AlignedScan, template: &Template, frame: &Frame, prn: Vec3) -> Found {
    let positions = template.mesh.positions();
    let centroid = positions.iter().copied().sum::<Vec3>() / positions.len() as f32;
    let radius = frame.radius(0.5 * prn.distance(centroid));
    let forward = frame.direction(FORWARD);
    let wide = Search {
        scan,
        frame,
        centre: frame.centre(prn),
        radius,
    };
    let candidates = wide.vertices(false);
    let Some(coarse) =
        most_anterior_region(scan, &candidates, forward, frame.radius(NOSE_SMOOTHING))
    else {
        return not_found("prn", wide.centre);
    };
    let narrow = Search {
        scan,
        frame,
        centre: scan.surface.positions()[coarse as usize],
        radius: radius / 5.0,
    };
    let caps: Vec<u32> = narrow
        .vertices(false)
        .into_iter()
        .filter(|&v| scan.curvature[v as usize].shape_index() > 0.5)
        .collect();
    let tip = most_anterior_region(scan, &caps, forward, frame.radius(NOSE_SMOOTHING / 2.0))
        .unwrap_or(coarse);
    let forward_of = |w: u32| scan.surface.positions()[w as usize].dot(forward);
    let position = peak::refine(scan, tip, forward_of);
    wide.report("prn", tip, position, candidates.len(), false)
}

/// One sphere search.
struct Search<'a> {
    scan: &'a AlignedScan<'a>,
    frame: &'a Frame,
    centre: Vec3,
    radius: f32,
}

impl Search<'_> {
    fn vertices(&self, midline: bool) -> Vec<u32> {
        let mut found = self.scan.surface.vertices_within(self.centre, self.radius);
        if midline {
            let positions = self.scan.surface.positions();
            let band = self.frame.radius(MIDLINE_BAND);
            found.retain(|&v| self.frame.off_midline(positions[v as usize]) <= band);
        }
        found
    }

    /// The surface area the search covers: a disc, or its midline band.
    fn area(&self, midline: bool) -> f32 {
        if midline {
            4.0 * self.frame.radius(MIDLINE_BAND) * self.radius
        } else {
            std::f32::consts::PI * self.radius * self.radius
        }
    }

    fn run(&self, name: &str, rule: Rule, concavity: &[f32]) -> Found {
        let midline = matches!(
            rule,
            Rule::Prominent { midline: true, .. }
                | Rule::Deepest
                | Rule::Concave { midline: true, .. }
        );
        let candidates = self.vertices(midline);
        // The region's soft edges, once per candidate: the rule's weights and the concave
        // share both read them.
        let edges: Vec<f32> = candidates
            .iter()
            .map(|&v| self.ln_edges(v, midline))
            .collect();
        let weighted: Vec<Weighted> = match rule {
            Rule::NoseTip => unreachable!("the nose tip has its own search"),
            Rule::Prominent {
                direction, facing, ..
            } => {
                let direction = self.frame.direction(direction);
                self.weigh(&candidates, &edges, |v| {
                    // Convex first: a fold in front of the feature does not count.
                    let curvature = &self.scan.curvature[v as usize];
                    let convex = soft::ln_sigmoid(curvature.mean() / CONVEX_SOFTNESS);
                    let faces = if facing {
                        faces_along(curvature, direction)
                    } else {
                        0.0
                    };
                    self.height(v, direction) + convex + faces
                })
            }
            Rule::Deepest => {
                let back = -self.frame.direction(FORWARD);
                self.weigh(&candidates, &edges, |v| self.height(v, back))
            }
            Rule::Concave { pick, .. } => {
                let (share, spread) = concavity_scale(&candidates, &edges, concavity);
                let toward = pick.toward();
                let side = self.frame.direction(toward.direction);
                let side_softness = self.frame.radius(toward.softness);
                self.weigh(&candidates, &edges, |v| {
                    let more_concave = share - concavity[v as usize];
                    let out = (self.position(v) - self.centre).dot(side) / side_softness;
                    let concave = match pick {
                        Pick::MostConcave(_) => more_concave / (CONCAVITY_SOFTNESS * spread),
                        // Among the most concave: a gate, not a measure.
                        Pick::Farthest(_) => {
                            soft::ln_sigmoid(more_concave / (CONCAVE_SHARE_SOFTNESS * spread))
                        }
                    };
                    concave + out
                })
            }
        };
        match soft::soft_extreme(self.scan, &weighted) {
            Some((vertex, position))
                if candidates.len() >= MIN_VERTICES
                    && self.scan.coverage(candidates.len(), self.area(midline)) >= MIN_COVERAGE =>
            {
                let (vertex, position) = if midline {
                    self.onto_midline(position)
                } else {
                    (vertex, position)
                };
                self.report(name, vertex, position, candidates.len(), midline)
            }
            _ => not_found(name, self.centre),
        }
    }

    /// A midline point's soft extreme, taken across onto the midline plane (and back onto
    /// the surface), with the vertex closest to it.
    ///
    /// The band's candidates are weighed by the rule alone, so where one side of the band
    /// scores better (a lip fuller or more forward on one side) the weighted mean leans that
    /// way: on james the upper and lower lips were found 2-3 mm to the left of the nose's
    /// midline and of the annotated lip points, and every lip marker the warp carries
    /// followed them. A midline point is on the midline by definition; only its height and
    /// depth are the rule's. Taken onto the plane (with the 4 mm band of then), james's
    /// points 17-67 went from 4.34 to 3.98% (outer lips 4.67 -> 3.93%, inner 3.33 -> 2.16%)
    /// and bench/accuracy's synthetic headline from 3.80 to 3.72%.
    fn onto_midline(&self, position: Vec3) -> (u32, Vec3) {
        let surface = self.scan.surface;
        let on_surface = surface
            .closest_point(self.frame.onto_midline_plane(position))
            .position;
        (surface.closest_vertex(on_surface), on_surface)
    }

    /// How far along `direction` a vertex lies, in units of [`HEIGHT_SOFTNESS`].
    fn height(&self, vertex: u32, direction: Vec3) -> f32 {
        (self.position(vertex) - self.centre).dot(direction) / self.frame.radius(HEIGHT_SOFTNESS)
    }

    /// The candidates with their log-weights: the rule's `score` plus the region's soft
    /// `edges` (the log-weight at each candidate, in order).
    fn weigh(
        &self,
        candidates: &[u32],
        edges: &[f32],
        score: impl Fn(u32) -> f32,
    ) -> Vec<Weighted> {
        candidates
            .iter()
            .zip(edges)
            .map(|(&v, &edge)| (v, score(v) + edge))
            .collect()
    }

    /// The log-weight of the search region's smooth edges at `vertex`: the sphere's, and the
    /// midline band's.
    fn ln_edges(&self, vertex: u32, midline: bool) -> f32 {
        let p = self.position(vertex);
        let mut edges = soft::ln_taper(p.distance(self.centre), self.radius, EDGE_FADE);
        if midline {
            let band = self.frame.radius(MIDLINE_BAND);
            edges += soft::ln_taper(self.frame.off_midline(p), band, EDGE_FADE);
        }
        edges
    }

    fn position(&self, vertex: u32) -> Vec3 {
        self.scan.surface.positions()[vertex as usize]
    }

    /// Confidence falls with the distance from the sphere's centre (a point at the edge of
    /// its sphere may belong to a neighbour's feature) and with sparse coverage.
    fn report(
        &self,
        name: &str,
        vertex: u32,
        position: Vec3,
        candidates: usize,
        midline: bool,
    ) -> Found {
        let offset = (position.distance(self.centre) / self.radius).min(1.0);
        let coverage = self.scan.coverage(candidates, self.area(midline));
        Found {
            name: name.to_owned(),
            vertex: Some(vertex),
            position,
            confidence: (1.0 - 0.5 * offset * offset) * coverage,
            placed_by_profile: false,
        }
    }
}

fn not_found(name: &str, position: Vec3) -> Found {
    Found {
        name: name.to_owned(),
        vertex: None,
        position,
        confidence: 0.0,
        placed_by_profile: false,
    }
}

/// Radius (metres) over which the coarse nose-tip search averages how far forward the
/// surface is: a spike the cleanup left or a lump on the cheek is smaller than this, the nose
/// is much larger.
const NOSE_SMOOTHING: f32 = 0.005;

/// The vertex whose surroundings (within `radius`) lie farthest along `direction` on average.
/// A vertex with few others around it (a spike standing off the surface) does not count.
fn most_anterior_region(
    scan: &AlignedScan,
    vertices: &[u32],
    direction: Vec3,
    radius: f32,
) -> Option<u32> {
    let positions = scan.surface.positions();
    let disc = std::f32::consts::PI * radius * radius;
    let reach = |v: u32| {
        let around = scan.surface.vertices_within(positions[v as usize], radius);
        if scan.coverage(around.len(), disc) < MIN_COVERAGE {
            return f32::NEG_INFINITY;
        }
        around
            .iter()
            .map(|&u| positions[u as usize].dot(direction))
            .sum::<f32>()
            / around.len() as f32
    };
    // Only vertices near the front can win; this keeps the neighbourhood queries few.
    let front = most_along(scan, vertices, direction)?;
    let depth_limit = positions[front as usize].dot(direction) - 4.0 * radius;
    vertices
        .iter()
        .copied()
        .filter(|&v| positions[v as usize].dot(direction) >= depth_limit)
        .map(|v| (reach(v), v))
        .filter(|(score, _)| score.is_finite())
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, v)| v)
}

/// The vertex farthest along `direction`.
fn most_along(scan: &AlignedScan, vertices: &[u32], direction: Vec3) -> Option<u32> {
    let positions = scan.surface.positions();
    vertices.iter().copied().max_by(|&a, &b| {
        let (pa, pb) = (positions[a as usize], positions[b as usize]);
        pa.dot(direction).total_cmp(&pb.dot(direction))
    })
}

/// The concavity at the [`CONCAVE_SHARE`] quantile of the candidates, and its spread (the
/// median less that, kept above zero). Each candidate counts as much as the region's soft
/// edges (`edges`, log-weights) let it, and the quantiles are read between values, so that
/// a vertex entering the sphere enters the quantile gradually, not at once as a whole
/// vertex.
fn concavity_scale(candidates: &[u32], edges: &[f32], concavity: &[f32]) -> (f32, f32) {
    let mut weighted: Vec<(f32, f32)> = candidates
        .iter()
        .zip(edges)
        .map(|(&v, &edge)| (concavity[v as usize], edge.exp()))
        .filter(|&(_, w)| w > 0.0)
        .collect();
    weighted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let Some(share) = weighted_quantile(&weighted, CONCAVE_SHARE) else {
        return (0.0, 1.0);
    };
    let median = weighted_quantile(&weighted, 0.5).unwrap_or(share);
    (share, (median - share).max(f32::EPSILON))
}

/// The `q` quantile of `sorted` (value, weight) pairs, sorted by value: each value stands at
/// the middle of its weight's stretch of the cumulative weight, and the quantile is
/// interpolated between the two values around `q` of the total. None when no weight.
fn weighted_quantile(sorted: &[(f32, f32)], q: f32) -> Option<f32> {
    let total: f32 = sorted.iter().map(|&(_, w)| w).sum();
    if sorted.is_empty() || total <= 0.0 {
        return None;
    }
    let target = q * total;
    let mut before = 0.0;
    let mut previous: Option<(f32, f32)> = None;
    for &(value, weight) in sorted {
        let at = before + 0.5 * weight;
        if at >= target {
            return Some(match previous {
                Some((v0, a0)) if at > a0 => v0 + (value - v0) * (target - a0) / (at - a0),
                _ => value,
            });
        }
        previous = Some((value, at));
        before += weight;
    }
    previous.map(|(value, _)| value)
}

/// The log-gate of "the surface at this vertex faces along `direction`" (either side: the
/// fitted normal's orientation does not matter, only that it is not across the direction).
fn faces_along(curvature: &Curvature, direction: Vec3) -> f32 {
    let normal = curvature.dir1.cross(curvature.dir2).normalize_or_zero();
    soft::ln_sigmoid((normal.dot(direction).abs() - FACING_MIN_COSINE) / FACING_SOFTNESS)
}

/// Mean curvature averaged over each vertex and its neighbours: a scanner's noise of a tenth
/// of a millimetre makes single-vertex curvature at 1 mm spacing jump by tens of 1/m.
fn smoothed_mean_curvature(scan: &AlignedScan) -> Vec<f32> {
    let topology = scan.surface.topology();
    let mut sum: Vec<f32> = scan.curvature.iter().map(Curvature::mean).collect();
    let mut count = vec![1.0f32; sum.len()];
    for &[a, b] in topology.edges() {
        let (a, b) = (a as usize, b as usize);
        let (ha, hb) = (scan.curvature[a].mean(), scan.curvature[b].mean());
        sum[a] += hb;
        sum[b] += ha;
        count[a] += 1.0;
        count[b] += 1.0;
    }
    sum.iter().zip(&count).map(|(s, c)| s / c).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_weighted_quantile_is_read_between_values_and_moves_with_the_weights() {
        let even = [(1.0, 1.0), (2.0, 1.0), (3.0, 1.0), (4.0, 1.0)];
        // The values stand at 0.5, 1.5, 2.5 and 3.5 of the total 4.
        assert_eq!(weighted_quantile(&even, 0.5), Some(2.5));
        assert_eq!(weighted_quantile(&even, 0.0), Some(1.0));
        assert_eq!(weighted_quantile(&even, 1.0), Some(4.0));
        // A candidate fading in at the region's edge moves the quantile a little, not a step.
        let faint = [(0.0, 1e-4), (1.0, 1.0), (2.0, 1.0), (3.0, 1.0), (4.0, 1.0)];
        let moved = weighted_quantile(&faint, 0.5).unwrap();
        assert!((moved - 2.5).abs() < 1e-3, "{moved}");
        assert_eq!(weighted_quantile(&[], 0.5), None);
        assert_eq!(weighted_quantile(&[(1.0, 0.0)], 0.5), None);
    }

    #[test]
    fn the_upper_lip_sphere_follows_the_subnasale_and_the_stomion_in_height() {
        let template = Template::builtin();
        let frame = Frame {
            guess: Similarity::IDENTITY,
            midline_point: Vec3::ZERO,
            midline_normal: LEFT,
        };
        let point = |name: &str| template.fiducial(name).unwrap();
        let found_at = |name: &str, position: Vec3| Found {
            name: name.to_owned(),
            vertex: Some(0),
            position,
            confidence: 1.0,
            placed_by_profile: false,
        };
        let (sn, sto, ls) = (point("sn"), point("sto"), point("ls"));
        let share = (ls.position.z - sn.position.z) / (sto.position.z - sn.position.z);
        // A smile drops the stomion 6 mm: the sphere drops by the lip's share of that, and
        // keeps the template's depth and side.
        let drop = 0.006;
        let above = found_at("sn", sn.position);
        let below = found_at("sto", sto.position - UP * drop);
        let centre = between(&frame, &template, ls, Some(&above), Some(&below));
        let expected = ls.position - UP * drop * share;
        assert!(
            centre.distance(expected) < 1e-6,
            "{centre} against {expected}"
        );
        // Without both ends the pose alone places it.
        let lost = Found {
            vertex: None,
            ..below.clone()
        };
        assert_eq!(
            between(&frame, &template, ls, Some(&above), Some(&lost)),
            ls.position
        );
        assert_eq!(
            between(&frame, &template, ls, None, Some(&below)),
            ls.position
        );
    }

    #[test]
    fn every_builtin_fiducial_has_a_rule() {
        let template = Template::builtin();
        for fiducial in &template.fiducials {
            assert!(rule_of(&fiducial.name).is_some(), "{}", fiducial.name);
        }
    }

    #[test]
    fn search_spheres_do_not_reach_a_neighbour_of_the_same_kind() {
        // Two fiducials found by the same rule must not share candidates, or both could land
        // on the same feature.
        let template = Template::builtin();
        for (i, a) in template.fiducials.iter().enumerate() {
            for b in &template.fiducials[i + 1..] {
                let (Some((rule_a, ra)), Some((rule_b, rb))) = (rule_of(&a.name), rule_of(&b.name))
                else {
                    continue;
                };
                if rule_a == rule_b {
                    let gap = a.position.distance(b.position);
                    assert!(
                        ra + rb <= gap,
                        "{} and {}: {gap} < {ra} + {rb}",
                        a.name,
                        b.name
                    );
                }
            }
        }
    }
}
