"""Step 3 of the template build: the two marker sets, placed from the fiducials.

`ibug68` follows the usual 68-point markup (0-based; 0-16 jaw from the actor's right ear to
the left, 17-26 brows, 27-35 nose, 36-47 eyes, 48-67 lips). On a mesh without texture,
points that the markup defines by colour (brows, vermilion border) are placed by their
typical geometry relative to the fiducials; the ICT FaceKit comparison in the build report
shows how far that lands from an independent annotation.

`mocap` is a facial-capture layout of 58 markers (8 on the midline, 25 a side): each is a target near the skin, given by
fiducials and offsets (metres), projected onto the skin along a view direction.
"""

from __future__ import annotations

import numpy as np

from template_surface import FRONT, Surface, SurfacePoint

SIDES = (("R", -1.0), ("L", 1.0))


# -- ibug68 ------------------------------------------------------------------------------


def jaw_contour(surface: Surface, f: dict[str, np.ndarray]) -> list[int]:
    """ibug 0-16: the face's outline seen from the front, from the actor's right (level
    with a point 1 cm under the eye corners) around the chin to the left. The outline is
    where the skin turns away from the viewer (normal across the view), in front of the ears;
    its points are taken at 17 even angles around the nose tip."""
    p, normals = surface.positions, surface.normals()
    top = f["ex_R"][2] - 0.01
    outline = surface.skin & (np.abs(normals[:, 1]) < 0.25) & (p[:, 2] < top + 0.002)
    outline &= p[:, 1] < f["ex_L"][1] + 0.06
    centre = f["prn"][[0, 2]]
    xz = p[:, [0, 2]] - centre
    angle = np.degrees(np.arctan2(xz[:, 1], xz[:, 0])) % 360
    radius = np.linalg.norm(xz, axis=1)
    # The outline's two ends: its outermost points level with `top` on either side.
    level = outline & (p[:, 2] > top - 0.002)
    ends = [np.where(level & (sign * p[:, 0] > 0))[0] for _, sign in SIDES]
    right, left = (e[np.argmax(np.abs(p[e, 0]))] for e in ends)
    start, end = angle[right], 360 + angle[left]
    points = []
    for target in np.linspace(start, end, 17) % 360:
        near = outline & (np.abs((angle - target + 180) % 360 - 180) < 2.0)
        candidates = np.where(near)[0]
        points.append(int(candidates[np.argmax(radius[candidates])]))
    return points


def eyelid_points(surface: Surface, f: dict[str, np.ndarray], side: str) -> dict[str, int]:
    """Upper and lower lid points at a third and two thirds of the way between the corners,
    on the eye opening's border."""
    opening = next(h for h in surface.skin_holes()
                   if np.sign(surface.positions[h, 0].mean()) == (1 if side == "L" else -1)
                   and surface.positions[h, 2].mean() > f["prn"][2])
    ex, en = f[f"ex_{side}"], f[f"en_{side}"]
    p = surface.positions[opening]
    line_z = en[2] + (p[:, 0] - en[0]) / (ex[0] - en[0]) * (ex[2] - en[2])
    points = {}
    for lid, above in (("up", True), ("lo", False)):
        part = opening[(p[:, 2] > line_z) == above]
        for share in (1 / 3, 2 / 3):
            x = ex[0] + share * (en[0] - ex[0])
            points[f"{lid}_{share:.2f}"] = int(part[np.argmin(np.abs(surface.positions[part, 0] - x))])
    return points


# Inner lip points 61/63/65/67 sit this share of the way from the midline to the corners.
INNER_LIP_SHARE = 0.37


def mouth_slit_points(surface: Surface, f: dict[str, np.ndarray]) -> dict[str, int]:
    """Inner lip points on the mouth slit's border: near the corners, and at the middle and
    part-way out on the upper and lower edges."""
    slit = surface.mouth_slit()
    p = surface.positions[slit]
    corner_z = (f["ch_L"][2] + f["ch_R"][2]) / 2
    half = f["ch_L"][0]
    points = {}
    for edge, above in (("up", True), ("lo", False)):
        part = slit[(p[:, 2] > corner_z) == above]
        for x in (-INNER_LIP_SHARE * half, 0.0, INNER_LIP_SHARE * half):
            points[f"{edge}_{x:+.4f}"] = int(part[np.argmin(np.abs(surface.positions[part, 0] - x))])
    for side, sign in SIDES:
        x = sign * (half - 0.003)
        points[f"corner_{side}"] = int(slit[np.argmin(np.abs(p[:, 0] - x) + 10 * (p[:, 2] - corner_z) ** 2)])
    return points


def ibug68(surface: Surface, f: dict[str, np.ndarray]) -> list[SurfacePoint]:
    points: list[SurfacePoint | None] = [None] * 68
    vertex = lambda i, description, v: surface.at_vertex(f"ibug_{i:02d}", description, v)
    projected = lambda i, description, target, fiducials: surface.projected(
        f"ibug_{i:02d}", description, target, FRONT, fiducials)

    for i, v in enumerate(jaw_contour(surface, f)):
        points[i] = vertex(i, f"jaw outline, {i} of 0-16 (actor's right to left)", v)

    # Brows: lateral to medial on the right (17-21), medial to lateral on the left (22-26),
    # over the brow ridge at typical heights above the eye corners' line.
    heights = (0.016, 0.023, 0.026, 0.025, 0.021)
    for side, sign in SIDES:
        ex, en = f[f"ex_{side}"], f[f"en_{side}"]
        eye_z = (ex[2] + en[2]) / 2
        xs = np.linspace(abs(ex[0]) + 0.011, abs(en[0]) - 0.009, 5)
        order = range(17, 22) if side == "R" else range(26, 21, -1)
        for i, x, h in zip(order, xs, heights):
            points[i] = projected(i, f"{'right' if side == 'R' else 'left'} brow", [sign * x, f["prn"][1], eye_z + h],
                                  (f"ex_{side}", f"en_{side}"))

    # Nose bridge from the nasion to the tip, evenly in height, on the midline.
    for k, i in enumerate(range(27, 31)):
        z = f["n"][2] + k / 3 * (f["prn"][2] - f["n"][2])
        points[i] = projected(i, "nose bridge (27 nasion level, 30 tip)", [0.0, f["prn"][1], z], ("n", "prn"))

    # Nose base: subnasale in the middle, the alar bases at the ends, three quarters of the
    # way out to the alae. At 0.7 the estimated bases sat medial and forward of both
    # independent annotations (bench/accuracy; 30 ICT FaceKit scans: 0.7 mm medial, 0.9 mm
    # forward; james: 1.6 and 3.6 mm medial, 1.1 and 2.5 mm forward). At 0.75 their mean
    # errors went 1.75 / 1.63 -> 1.27 / 1.20 mm on those ICT scans, 1.35 / 1.44 -> 1.21 / 1.01
    # on 30 scans of other identities, 2.96 / 5.53 -> 2.36 / 4.64 on james (0.8: 1.51 / 1.62
    # on ICT). Against ICT's neutral head itself they now sit 0.7-1.6 mm lateral of its
    # points, where they were within 0.2 mm: the warp of the estimate draws them in.
    # The nostrils' bottoms 32 and 34 sit lower than the alar bases, 0.15 of the way up from
    # the subnasale to the alae rather than 0.3 (4 mm above the subnasale, where both
    # annotations had them 1-2.5 mm lower): their mean errors went 2.79 / 2.91 -> 1.13 / 1.11
    # mm on 30 ICT scans, 2.33 / 2.25 -> 0.89 / 0.94 on 30 of other identities, 1.56 / 1.71 ->
    # 0.19 / 1.14 on james. Against ICT's neutral head itself they now sit 3.2 mm low where
    # they were 1.1 mm low: on a scan the warp and the projection lift them.
    al = abs(f["al_L"][0])
    points[33] = vertex(33, "nose base: subnasale", surface_vertex(surface, f["sn"]))
    for i, share, lift in ((31, -0.75, 0.3), (32, -0.35, 0.15), (34, 0.35, 0.15), (35, 0.75, 0.3)):
        z = f["sn"][2] + lift * (f["al_L"][2] - f["sn"][2])
        points[i] = projected(i, "nose base (31 right ala base, 33 subnasale, 35 left)",
                              [share * al, f["prn"][1], z], ("sn", "al_L", "al_R"))

    for side, corner_out, corner_in, up, lo in (("R", 36, 39, (37, 38), (41, 40)), ("L", 45, 42, (44, 43), (46, 47))):
        lids = eyelid_points(surface, f, side)
        points[corner_out] = vertex(corner_out, "outer eye corner", surface_vertex(surface, f[f"ex_{side}"]))
        points[corner_in] = vertex(corner_in, "inner eye corner", surface_vertex(surface, f[f"en_{side}"]))
        points[up[0]] = vertex(up[0], "upper lid, outer third", lids["up_0.33"])
        points[up[1]] = vertex(up[1], "upper lid, inner third", lids["up_0.67"])
        points[lo[0]] = vertex(lo[0], "lower lid, outer third", lids["lo_0.33"])
        points[lo[1]] = vertex(lo[1], "lower lid, inner third", lids["lo_0.67"])

    # Outer lips: corners at the cheilia, the vermilion border on a curve from the corners
    # up to 2 mm above labrale superius and down to 3 mm below labrale inferius. The upper
    # border's midpoint is labrale superius itself, the dip of the Cupid's bow below its
    # peaks (50, 52). On the curve's top it was estimated too high by both independent
    # annotations (bench/accuracy, point 51: 2.5 mm on 30 ICT FaceKit scans, 5.5 mm on
    # james); at labrale superius its mean error went 2.96 -> 2.08 mm on those ICT scans,
    # 2.04 -> 1.47 on 30 scans of other identities, 6.79 -> 5.70 on james. Against ICT's
    # neutral head itself it now sits 1.3 mm low instead of 0.7 mm high: the estimate finds
    # labrale superius a little high on a scan, and the marker follows it.
    half = f["ch_L"][0]
    top, bottom = f["ls"][2] + 0.002, f["li"][2] - 0.003
    corner_z = (f["ch_L"][2] + f["ch_R"][2]) / 2
    points[48] = vertex(48, "right mouth corner", surface_vertex(surface, f["ch_R"]))
    points[54] = vertex(54, "left mouth corner", surface_vertex(surface, f["ch_L"]))
    points[51] = vertex(51, "upper lip, midline: labrale superius", surface_vertex(surface, f["ls"]))
    for i, share in ((49, -0.65), (50, -0.3), (52, 0.3), (53, 0.65)):
        z = corner_z + (top - corner_z) * (1 - share**2)
        points[i] = projected(i, "upper lip, vermilion border", [share * half, f["prn"][1], z], ("ls", "ch_L", "ch_R"))
    for i, share in ((55, 0.65), (56, 0.3), (57, 0.0), (58, -0.3), (59, -0.65)):
        z = corner_z - (corner_z - bottom) * (1 - share**2)
        points[i] = projected(i, "lower lip, vermilion border", [share * half, f["prn"][1], z], ("li", "ch_L", "ch_R"))

    slit = mouth_slit_points(surface, f)
    side = INNER_LIP_SHARE * half
    inner = {60: "corner_R", 61: f"up_{-side:+.4f}", 62: "up_+0.0000", 63: f"up_{side:+.4f}",
             64: "corner_L", 65: f"lo_{side:+.4f}", 66: "lo_+0.0000", 67: f"lo_{-side:+.4f}"}
    for i, key in inner.items():
        points[i] = vertex(i, "inner lip line", slit[key])
    return points


def surface_vertex(surface: Surface, position: np.ndarray) -> int:
    return int(np.argmin(np.linalg.norm(surface.positions - position, axis=1)))


# -- mocap -------------------------------------------------------------------------------

MOCAP_MIN_SPACING = 0.010  # m


def mocap(surface: Surface, f: dict[str, np.ndarray]) -> list[SurfacePoint]:
    """58 markers. Each target is a frontal-plane position (x, z) built from fiducials, so
    the layout scales with the face, and the marker is the skin seen there from the front."""
    eye_z = (f["en_L"][2] + f["ex_L"][2]) / 2
    eye_w = f["ex_L"][0] - f["en_L"][0]
    brow_z = eye_z + 0.02
    face_y = f["prn"][1]
    markers = []

    def add(name, description, target, fiducials):
        markers.append(surface.projected(name, description, np.array(target, dtype=float), FRONT, tuple(fiducials)))

    # Forehead: a row above the brows, and the upper forehead on the midline.
    add("FOREHEAD_C", "forehead, midline, 4 cm above the nasion", [0, face_y, f["n"][2] + 0.04], ["n", "g"])
    add("FOREHEAD_UP_C", "upper forehead, midline", [0, face_y, f["n"][2] + 0.065], ["n", "g"])
    add("NOSE_BRIDGE", "nasal root, on the nasion", f["n"] + [0, -0.01, 0], ["n"])
    add("NOSE_TIP", "nose tip, just above pronasale", f["prn"] + [0, -0.01, 0.003], ["prn"])
    add("LIP_UP_C", "upper lip, midline, on labrale superius", f["ls"] + [0, -0.01, 0], ["ls"])
    add("LIP_LO_C", "lower lip, midline, on labrale inferius", f["li"] + [0, -0.01, 0], ["li"])
    add("CHIN_FOLD", "labiomental fold, midline, on sublabiale", f["sl"] + [0, -0.01, 0], ["sl"])
    add("CHIN_C", "chin, midline, between pogonion and menton", (f["pg"] + f["me"]) / 2 + [0, -0.01, 0], ["pg", "me"])

    for side, s in SIDES:
        ex, en, al, ch = f[f"ex_{side}"], f[f"en_{side}"], f[f"al_{side}"], f[f"ch_{side}"]
        inner_x, outer_x = en[0], ex[0]
        mid_x = (inner_x + outer_x) / 2
        add(f"FOREHEAD_{side}", "forehead, above the middle of the eye", [mid_x, face_y, f["n"][2] + 0.04], ["n", f"ex_{side}", f"en_{side}"])
        add(f"FOREHEAD_UP_{side}", "upper forehead, above the eye's outer third",
            [mid_x + s * 0.25 * abs(eye_w), face_y, f["n"][2] + 0.065], ["n", f"ex_{side}"])
        add(f"BROW_IN_{side}", "inner end of the brow", [inner_x - s * 0.002, face_y, brow_z - 0.002], [f"en_{side}"])
        add(f"BROW_MID_{side}", "middle of the brow", [mid_x, face_y, brow_z + 0.003], [f"en_{side}", f"ex_{side}"])
        add(f"BROW_OUT_{side}", "outer end of the brow", [outer_x + s * 0.006, face_y, brow_z - 0.002], [f"ex_{side}"])
        add(f"EYELID_UP_{side}", "upper eyelid crease, above the pupil", [mid_x, face_y, eye_z + 0.009], [f"en_{side}", f"ex_{side}"])
        add(f"EYELID_LO_{side}", "lower eyelid, below the pupil", [mid_x, face_y, eye_z - 0.008], [f"en_{side}", f"ex_{side}"])
        add(f"EYE_OUT_{side}", "beside the outer eye corner", [outer_x + s * 0.009, face_y, eye_z], [f"ex_{side}"])
        add(f"TEMPLE_{side}", "temple, level with the brow", [outer_x + s * 0.016, face_y, brow_z + 0.004], [f"ex_{side}"])
        add(f"NOSE_SIDE_{side}", "side of the nasal bridge, level with the eye corners",
            [inner_x * 0.45, face_y, eye_z - 0.01], ["n", f"en_{side}"])
        add(f"SNEER_{side}", "upper ala, where the nose wrinkles", [al[0] * 0.75, face_y, al[2] + 0.008], [f"al_{side}"])
        add(f"NOSTRIL_{side}", "alar base, beside the nostril", [al[0] * 0.8, face_y, f["sn"][2] + 0.002],
            [f"al_{side}", "sn"])
        add(f"CHEEK_UP_{side}", "infraorbital cheek, below the lower lid", [mid_x, face_y, eye_z - 0.02], [f"en_{side}", f"ex_{side}"])
        add(f"CHEEK_BONE_{side}", "cheekbone, below the outer eye corner", [outer_x + s * 0.004, face_y, eye_z - 0.027],
            [f"ex_{side}"])
        add(f"CHEEK_OUT_{side}", "lateral cheek, in front of the ear", [outer_x + s * 0.017, face_y, al[2] - 0.01],
            [f"ex_{side}", f"al_{side}"])
        add(f"CHEEK_MID_{side}", "mid cheek, beside the nasolabial fold", [mid_x + s * 0.008, face_y, al[2] - 0.001],
            [f"al_{side}", f"ex_{side}"])
        add(f"CHEEK_LO_{side}", "lower cheek, over the buccinator", [ch[0] + s * 0.016, face_y, ch[2] + 0.002],
            [f"ch_{side}"])
        add(f"NASOLABIAL_UP_{side}", "nasolabial fold, beside the ala", [al[0] + s * 0.01, face_y, al[2] - 0.006],
            [f"al_{side}"])
        add(f"NASOLABIAL_LO_{side}", "nasolabial fold, above the mouth corner", [ch[0] * 0.85 + s * 0.005, face_y, ch[2] + 0.012],
            [f"al_{side}", f"ch_{side}"])
        add(f"LIP_UP_{side}", "upper lip, halfway from the midline to the corner", [ch[0] * 0.5, face_y, f["ls"][2] - 0.002],
            ["ls", f"ch_{side}"])
        add(f"LIP_LO_{side}", "lower lip, halfway from the midline to the corner", [ch[0] * 0.5, face_y, f["li"][2] + 0.001],
            ["li", f"ch_{side}"])
        add(f"MOUTH_CORNER_{side}", "mouth corner, just outside the cheilion", [ch[0] + s * 0.003, face_y, ch[2]],
            [f"ch_{side}"])
        add(f"CHIN_{side}", "chin, beside the midline", [ch[0] * 0.55, face_y, f["pg"][2] + 0.004], ["pg", f"ch_{side}"])
        add(f"JAW_FRONT_{side}", "jaw line below the mouth corner", [ch[0] * 1.05, face_y, f["me"][2] + 0.008],
            [f"ch_{side}", "me"])
        add(f"JAW_{side}", "jaw line, halfway to the jaw angle", [ch[0] * 1.75, face_y, f["me"][2] + 0.018],
            [f"ch_{side}", f"ex_{side}", "me"])
    return markers
