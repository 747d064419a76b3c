"""Checks an `nlcs design --svg` drawing against the scene's `design --json`
(run by tests/cli/design.cmake for every shipped scene, issue 19 item 4):

- the drawing is to scale in mm: each beam starts at the lens (x = 0) as wide
  as the JSON's beam diameter, and one user unit is as wide as it is high;
- a scale bar exists and its drawn length is the length its label names;
- no two text boxes overlap, and no text box overlaps a beam, an optic, the
  detector, a ROI, a leader or the scale bar;
- every element lies inside the viewBox.

Text boxes are estimated from the font size as design/svg.cc does: 0.6 em per
character, 0.8 em above the baseline and 0.25 em below (a sans-serif glyph
averages about 0.55 em, so the box bounds the text).

usage: check_svg_layout.py LAYOUT.svg DESIGN.json
"""
import json
import re
import sys
import xml.etree.ElementTree as ET

CHAR_EM, ASCENT_EM, DESCENT_EM = 0.6, 0.8, 0.25

svg_path, json_path = sys.argv[1], sys.argv[2]
design = json.load(open(json_path))
root = ET.parse(svg_path).getroot()
NS = "{http://www.w3.org/2000/svg}"
name = svg_path


def fail(msg):
    sys.exit(f"{name}: {msg}")


def points(el):
    nums = [float(v) for v in re.split(r"[ ,]+", el.get("points").strip())]
    return list(zip(nums[0::2], nums[1::2]))


def text_box(el):
    font = float(el.get("font-size"))
    x, y = float(el.get("x")), float(el.get("y"))
    anchor = el.get("text-anchor", "start")
    w = CHAR_EM * font * len(el.text or "")
    x0 = {"start": x, "middle": x - w / 2, "end": x - w}[anchor]
    return (x0, y - ASCENT_EM * font, x0 + w, y + DESCENT_EM * font)


def shape(el):
    """('poly', [points]) for closed shapes and ('path', [points]) for lines."""
    tag = el.tag[len(NS):]
    g = lambda k: float(el.get(k))
    if tag == "rect":
        x, y, w, h = g("x"), g("y"), g("width"), g("height")
        return "poly", [(x, y), (x + w, y), (x + w, y + h), (x, y + h)]
    if tag == "line":
        return "path", [(g("x1"), g("y1")), (g("x2"), g("y2"))]
    if tag == "polygon":
        return "poly", points(el)
    if tag == "polyline":
        return "path", points(el)
    if tag == "ellipse":
        cx, cy, rx, ry = g("cx"), g("cy"), g("rx"), g("ry")
        return "poly", [(cx - rx, cy - ry), (cx + rx, cy - ry), (cx + rx, cy + ry), (cx - rx, cy + ry)]
    return None


def boxes_overlap(a, b):
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def segment_hits_box(p, q, box):
    """Liang-Barsky: does the segment pq enter the open box?"""
    x0, y0, x1, y1 = box
    t0, t1 = 0.0, 1.0
    dx, dy = q[0] - p[0], q[1] - p[1]
    for d, lo, hi, s in ((dx, x0, x1, p[0]), (dy, y0, y1, p[1])):
        if d == 0:
            if not (lo < s < hi):
                return False
            continue
        ta, tb = (lo - s) / d, (hi - s) / d
        t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t0 >= t1:
            return False
    return True


def inside(pt, poly):
    """Point strictly inside a polygon (ray casting)."""
    x, y = pt
    hit = False
    for (x1, y1), (x2, y2) in zip(poly, poly[1:] + poly[:1]):
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            hit = not hit
    return hit


def shape_hits_box(kind, pts, box):
    edges = list(zip(pts, pts[1:] + (pts[:1] if kind == "poly" else [])))
    if any(segment_hits_box(p, q, box) for p, q in edges):
        return True
    if kind == "poly":  # the box wholly inside the polygon
        return inside(((box[0] + box[2]) / 2, (box[1] + box[3]) / 2), pts)
    return False


vb = [float(v) for v in root.get("viewBox").split()]
view = (vb[0], vb[1], vb[0] + vb[2], vb[1] + vb[3])
px_per_x = float(root.get("width")) / vb[2]
px_per_y = float(root.get("height")) / vb[3]
if abs(px_per_x / px_per_y - 1) > 1e-3:  # width and height are printed to 1e-4
    fail(f"not to scale: {px_per_x} px per unit across, {px_per_y} down")

elements = [el for el in root.iter() if el.tag[len(NS):] in ("rect", "line", "polygon", "polyline", "ellipse", "text")]
texts = [el for el in elements if el.tag == NS + "text"]
shapes = [(el, shape(el)) for el in elements if el.tag != NS + "text" and el.get("class") != "background"]

# To scale in mm: every beam leaves the lens as wide as the beam.
diameter_mm = design["beam_diameter_m"] * 1e3
beams = [points(el) for el in root.iter(NS + "polygon") if el.get("class") == "beam"]
if len(beams) < len(design["channels"]):
    fail(f"{len(beams)} beams drawn for {len(design['channels'])} channels")
for pts in beams:
    at_lens = [y for x, y in pts if abs(x) < 1e-9]
    if at_lens and abs((max(at_lens) - min(at_lens)) - diameter_mm) > 1e-3 * diameter_mm:
        fail(f"a beam leaves the lens {max(at_lens) - min(at_lens)} units wide, the beam is {diameter_mm} mm")
if not any(any(abs(x) < 1e-9 for x, _ in pts) for pts in beams):
    fail("no beam starts at the lens")

# The scale bar: its line's length in mm is the length its label names.
bars = [el for el in root.iter(NS + "g") if el.get("id") == "scale-bar"]
if len(bars) != 1:
    fail(f"{len(bars)} scale bars")
bar_line = [el for el in bars[0] if el.get("class") == "scale-bar"]
bar_label = [el for el in bars[0] if el.get("class") == "scale-label"]
if len(bar_line) != 1 or len(bar_label) != 1:
    fail("the scale bar needs one line and one label")
m = re.fullmatch(r"([0-9.]+(?:e[-+]?[0-9]+)?) mm", bar_label[0].text or "")
if not m:
    fail(f"scale-bar label {bar_label[0].text!r} is not 'N mm'")
labelled = float(m.group(1))
(x1, y1), (x2, y2) = shape(bar_line[0])[1]
drawn = abs(x2 - x1)
if y1 != y2 or abs(drawn - labelled) > 1e-6 * labelled:
    fail(f"the scale bar is drawn {drawn} mm long ({drawn * px_per_x:.1f} px) but labelled {labelled} mm")
if not re.fullmatch(r"[125]0*(\.0*)?|0\.0*[125]", f"{labelled:g}"):
    fail(f"scale bar of {labelled} mm is not a round length")

# Labels: none overlaps another, nor any drawn shape.
boxes = [(el, text_box(el)) for el in texts]
labels = [t for t in texts if t.get("class") == "label"]
if len(labels) != len(design["channels"]):
    fail(f"{len(labels)} channel labels for {len(design['channels'])} channels")
for i, (a, ba) in enumerate(boxes):
    for b, bb in boxes[i + 1:]:
        if boxes_overlap(ba, bb):
            fail(f"labels overlap: {a.text!r} and {b.text!r}")
    for el, (kind, pts) in shapes:
        if shape_hits_box(kind, pts, ba):
            fail(f"label {a.text!r} overlaps a {el.get('class')} {el.tag[len(NS):]}")

# Everything inside the viewBox.
for el, (kind, pts) in shapes:
    for x, y in pts:
        if not (view[0] <= x <= view[2] and view[1] <= y <= view[3]):
            fail(f"a {el.get('class')} {el.tag[len(NS):]} reaches ({x}, {y}), outside the viewBox {vb}")
for el, b in boxes:
    if not (view[0] <= b[0] and b[2] <= view[2] and view[1] <= b[1] and b[3] <= view[3]):
        fail(f"text {el.text!r} (box {b}) leaves the viewBox {vb}")
print(f"{name}: scale bar {labelled:g} mm, {len(labels)} labels clear, all inside the viewBox")
