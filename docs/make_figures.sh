#!/usr/bin/env bash
# Remake docs/overlay.png and docs/viewer.png from a synthetic capture, with the commands the README shows.
# Needs the installed hullpose (make install) and Debian's chromium; writes its scratch files under $WORK.
set -euo pipefail
cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.."
HP=${HP:-.venv/bin/hullpose}
WORK=${WORK:-$(mktemp -d)}
"$HP" synth "$WORK/capture" --motion walk --frames 30 --cameras 8 --size 800x600 --seed 3
"$HP" run "$WORK/capture" -o "$WORK/result" --quiet
"$HP" overlay "$WORK/result" "$WORK/capture" --camera 02 --frames 12 -o "$WORK/overlay"
"$HP" view "$WORK/result" --hull -o "$WORK/viewer.html"
chromium --headless=new --no-sandbox --disable-gpu --hide-scrollbars --window-size=960,600 \
    --screenshot="$WORK/viewer.png" "file://$WORK/viewer.html#frame=12" 2>/dev/null
"$(dirname "$HP")/python" - "$WORK" <<'PY'
import sys, cv2
work = sys.argv[1]
img = cv2.imread(f"{work}/overlay/02_000012.png")
h, w = img.shape[:2]
cv2.imwrite("docs/overlay.png", img[h // 8 : h - h // 16, w // 4 : 3 * w // 4], [cv2.IMWRITE_PNG_COMPRESSION, 9])
cv2.imwrite("docs/viewer.png", cv2.imread(f"{work}/viewer.png"), [cv2.IMWRITE_PNG_COMPRESSION, 9])
PY
ls -l docs/*.png
