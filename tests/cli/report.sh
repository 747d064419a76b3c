#!/usr/bin/env bash
# `nlcs report` and the report `nlcs run` writes (issue 19, item 5): one
# self-contained HTML page, checked in headless Chromium. The page must load
# with no console error, its DOM must hold every section and each picture as
# a non-empty PNG data: URI, and its screenshot must show the pictures.
# Chromium writes only inside WORK (HOME and its profile there) and is killed
# on exit, pass or fail. Exit 77 (skipped) when chromium is not installed.
set -euo pipefail
NLCS=$1 SRC=$2 WORK=$3
PY=/usr/bin/python3
CHROMIUM=$(command -v chromium || true)
if [ -z "$CHROMIUM" ]; then
  echo "cli:report: skipped: chromium is not installed (tools/install-deps.sh installs it)"
  exit 77
fi
rm -rf "$WORK" && mkdir -p "$WORK/home" "$WORK/tmp" && cd "$WORK"
export HOME=$WORK/home XDG_CONFIG_HOME=$WORK/home/.config XDG_CACHE_HOME=$WORK/home/.cache TMPDIR=$WORK/tmp
fail() { echo "FAIL: $*"; exit 1; }

# Every Chromium started here runs in its own process group, killed on exit
# together with any helper process still naming this test's profile.
groups=()
cleanup() {
  for g in "${groups[@]}"; do kill -KILL -- "-$g" 2> /dev/null || true; done
  for pid in $(ps -eo pid=,args= | awk -v w="$WORK/profile" 'index($0, w) {print $1}'); do
    kill -KILL "$pid" 2> /dev/null || true
  done
}
trap cleanup EXIT
# chrome NAME URL ARGS...: headless Chromium on URL; stdout in NAME.out, its log in NAME.log.
chrome() {
  local name=$1 url=$2
  shift 2
  setsid timeout 120 "$CHROMIUM" --headless --no-sandbox --disable-gpu --no-first-run \
    --user-data-dir="$WORK/profile" --enable-logging=stderr --v=0 "$@" "$url" \
    > "$name.out" 2> "$name.log" &
  local pid=$!
  groups+=("$pid")
  wait "$pid" || fail "chromium on $url exited $? (log: $WORK/$name.log)"
}
# console_errors NAME: the page's console messages and failed loads in NAME.log.
console_errors() { grep -E "CONSOLE|Failed to load|ERR_(FILE|NAME|CONNECTION|ABORTED|INVALID)" "$1.log" || true; }

# The check can fail: a planted console error and a missing image are seen.
cat > planted.html <<'HTML'
<!DOCTYPE html><html><body><img src="missing.png"><script>console.error("planted error")</script></body></html>
HTML
chrome planted "file://$WORK/planted.html" --dump-dom
[ -n "$(console_errors planted)" ] || { cat planted.log; fail "the console check misses a planted error"; }

# A small run of the lab scene (coarse, so that it is quick), with a scene
# name that needs escaping.
small=(--set simulation.pupil_samples=96 --set simulation.pixel_oversample=1
       --set retrieval.grid=128 --set retrieval.pitch="64 um" --set detector.roi_margin=1.4
       --set retrieval.iterations=40)
"$NLCS" run "$SRC/scenes/lab-f500.toml" -o out "${small[@]}" -q > run.txt 2> run.err
grep -q "wrote out/report.html" run.txt || { cat run.txt; fail "nlcs run did not say it wrote out/report.html"; }
[ -s out/report.html ] || fail "nlcs run wrote no out/report.html"
"$NLCS" run "$SRC/scenes/lab-f500.toml" -o bare "${small[@]}" --no-report -q > /dev/null 2>&1
[ ! -e bare/report.html ] || fail "nlcs run --no-report wrote a report"
[ -e bare/result.h5 ] || fail "nlcs run --no-report wrote no result"

# nlcs report on the folder and on the result file gives the same page but for its own provenance.
"$NLCS" report out -o page.html > /dev/null
"$NLCS" report out/result.h5 -o page2.html > /dev/null
diff <(grep -v "report made by" page.html) <(grep -v "report made by" page2.html) > /dev/null \
  || fail "nlcs report DIR and nlcs report DIR/result.h5 differ"
# Pictures elsewhere are found with --png; none found gives a page that says so.
mkdir -p nopictures
"$NLCS" report out/result.h5 -o empty.html --png nopictures > /dev/null
grep -q "No pictures were found" empty.html || fail "a page without pictures does not say so"

# One line for each bad input.
one_line() {
  local what=$1 needle=$2
  shift 2
  local rc=0
  "$@" > bad.out 2> bad.err || rc=$?
  [ "$rc" -eq 1 ] || { cat bad.err; fail "$what: exit $rc, expected 1"; }
  [ "$(wc -l < bad.err)" -eq 1 ] || { cat bad.err; fail "$what: expected one line"; }
  grep -qF -- "$needle" bad.err || { cat bad.err; fail "$what: no '$needle' in the error"; }
}
one_line "missing input" "nothing: no such file or folder" "$NLCS" report nothing -o x.html
one_line "folder without a result" "folder holds no result.h5" "$NLCS" report nopictures -o x.html
one_line "not a result" "run.h5" "$NLCS" report out/run.h5 -o x.html
one_line "existing page" "page.html: exists; give --force" "$NLCS" report out -o page.html
one_line "page onto its input" "is also an input" "$NLCS" report out/result.h5 -o out/result.h5 --force
[ ! -e x.html ] || fail "a refused report left x.html"

# The page in Chromium: DOM, console, screenshot.
chrome dom "file://$WORK/out/report.html" --dump-dom
errors=$(console_errors dom)
[ -z "$errors" ] || fail "console errors on the report: $errors"
chrome shot "file://$WORK/out/report.html" --screenshot="$WORK/shot.png" --window-size=1200,3000 --hide-scrollbars
chrome shot-empty "file://$WORK/empty.html" --screenshot="$WORK/shot-empty.png" --window-size=1200,3000 --hide-scrollbars
errors=$(console_errors shot)
[ -z "$errors" ] || fail "console errors on the report: $errors"

$PY - "$WORK" <<'PYEOF'
import base64, html.parser, re, sys
import h5py
import matplotlib.image as mpimg
import numpy as np

work = sys.argv[1]
page = open(f"{work}/out/report.html", encoding="utf-8").read()
dom = open(f"{work}/dom.out", encoding="utf-8").read()

class Walk(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.ids, self.imgs, self.tags, self.bars, self.refs, self.text = set(), [], [], 0, [], []
    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.append(tag)
        if "id" in a: self.ids.add(a["id"])
        if tag == "img": self.imgs.append(a.get("src", ""))
        if tag == "rect" and a.get("class") == "bar": self.bars += 1
        for k in ("src", "href", "xlink:href", "action", "data"):
            if k in a: self.refs.append(a[k])
    def handle_data(self, d): self.text.append(d)

w = Walk(); w.feed(dom)
need = {"scene", "channels", "pictures", "zernike", "residual", "solver", "warnings", "provenance", "zernike-chart"}
assert need <= w.ids, f"missing sections: {need - w.ids}"
assert "script" not in w.tags, "the page has a script"
assert all(r.startswith("data:") for r in w.refs), f"a reference leaves the page: {[r[:40] for r in w.refs if not r.startswith('data:')]}"
for link in re.findall(r"https?://[^'\" )]+", page):
    assert link == "http://www.w3.org/2000/svg", f"the page names {link}"
# Every picture the run wrote, as a PNG that decodes to its file's bytes.
import os
pngs = sorted(f for f in os.listdir(f"{work}/out") if f.endswith(".png"))
assert len(pngs) == 6, pngs
assert len(w.imgs) == len(pngs), (len(w.imgs), pngs)
embedded = set()
for src in w.imgs:
    assert src.startswith("data:image/png;base64,"), src[:40]
    data = base64.b64decode(src.split(",", 1)[1], validate=True)
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000, len(data)
    embedded.add(data)
assert embedded == {open(f"{work}/out/{f}", "rb").read() for f in pngs}, "the embedded PNGs are not the run's"
# The numbers are the result file's.
r = h5py.File(f"{work}/out/result.h5", "r")
text = " ".join(w.text)
assert w.bars >= 30, f"{w.bars} Zernike bars"
rms = r["entry/residual"].attrs["rms_waves"]
assert f"{rms:.4g} waves" in text, ("residual", rms)
iterations = int(r["entry/summary"].attrs["iterations"])
assert str(iterations) in text
for name in ("z200", "z250", "z300", "z350"):
    assert name in text, name
# The channel table's z_eff of the lab scene: f 500 mm, z 200 mm -> 333.33 mm.
assert "333.33" in text, "z_eff of z200"
warnings = [s.decode() if isinstance(s, bytes) else s for s in r["entry/summary"].attrs["warnings"]]
assert warnings and all(wr in text for wr in warnings), "the warnings are not on the page"
assert "lab-f500" in text and "[detector]" in text, "the scene is not on the page"

# The screenshot shows the pictures: many distinct saturated colours (the
# colour maps), where the same page without its pictures has few.
def colours(path):
    img = mpimg.imread(path)[..., :3]
    assert img.shape[0] == 3000 and img.shape[1] == 1200, img.shape
    q = np.round(img * 63).astype(int)
    spread = q.max(axis=2) - q.min(axis=2)
    vivid = q[spread > 8]
    return len({tuple(c) for c in vivid}), float((img < 0.98).mean())
full, ink_full = colours(f"{work}/shot.png")
bare, ink_bare = colours(f"{work}/shot-empty.png")
print(f"screenshot: {full} distinct saturated colours ({bare} without pictures); "
      f"{100 * ink_full:.1f} % of pixels not white ({100 * ink_bare:.1f} %)")
assert ink_full > 0.05, "the screenshot is blank"
assert full > 400 and full > 4 * bare, "the screenshot does not show the pictures"
PYEOF
echo "cli:report: all checks passed"
