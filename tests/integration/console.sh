#!/usr/bin/env bash
# The operator's console in a real browser: tracker and animator on a rendered take, the console
# opened in headless Chromium (Selenium + chromedriver): the bar advances and the plots draw;
# Hold stops the violin's notes, Resume restarts them, Jump moves them and cues the tracker; a
# page without the token is read-only. Screenshots are kept in build/test-artefacts/console.
source "$(dirname "$0")/lib.sh" "$@"
ART="$BIN/../test-artefacts/console"
mkdir -p "$ART"
make_piece
PY=/usr/bin/python3  # Debian's, with python3-selenium
$PY -c "import selenium" 2>/dev/null || fail "python3-selenium is missing (scripts/deps test)"
[ -x /usr/bin/chromedriver ] || fail "chromium-driver is missing (scripts/deps test)"
CTRL=$($PY -c 'import socket; s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')

"$BIN/duet-animator" --bundle "$WORK/bundle" --listen 127.0.0.1:0 --port-file "$WORK/port" \
  --console 127.0.0.1:0 --console-url-file "$WORK/url" --tracker-control "127.0.0.1:$CTRL" \
  --notes "$WORK/notes.csv" --idle-exit 1.5 --quiet > "$WORK/animator.json" 2> "$WORK/animator.err" &
APID=$!
PIDS+=($APID)
for _ in $(seq 100); do [ -s "$WORK/url" ] && [ -s "$WORK/port" ] && break; sleep 0.1; done
[ -s "$WORK/url" ] || fail "the animator did not open its console: $(cat "$WORK/animator.err")"
grep -q "console: http://127.0.0.1:[0-9]*/?token=[0-9a-f]\{32\}" "$WORK/animator.err" || fail "the console's URL was not printed"

# The browser first (it takes seconds to start); it starts the tracker once the page is live.
TRACKER=("$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --lead-in 1
         --send "127.0.0.1:$(cat "$WORK/port")" --control "127.0.0.1:$CTRL" --quiet)
$PY - "$WORK" "$ART" "$(cat "$WORK/url")" "${TRACKER[@]}" <<'PY' || fail "the browser session failed"
import json, subprocess, sys, time, urllib.request
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.by import By
work, art, url, tracker = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4:]
base = url.split("/?")[0]
def status():
    with urllib.request.urlopen(base + "/api/status", timeout=2) as r:
        return json.load(r)
def until(what, cond, timeout=15):
    end = time.time() + timeout
    while time.time() < end:
        v = cond()
        if v: return v
        time.sleep(0.05)
    sys.exit(f"FAIL: timed out waiting for {what}; status {status()}")
opts = webdriver.ChromeOptions()
for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,900"):
    opts.add_argument(a)
drv = webdriver.Chrome(service=Service("/usr/bin/chromedriver"), options=opts)
proc = None
try:
    drv.get(url)
    text = lambda id: drv.find_element(By.ID, id).text
    until("the WebSocket", lambda: text("conn") == "live")
    assert text("mode") == "operator", text("mode")
    proc = subprocess.Popen(tracker, stdout=open(f"{work}/tracker.json", "w"), stderr=open(f"{work}/tracker.err", "w"))
    # The bar on the page advances with the music.
    until("tracking", lambda: status()["state"] == "tracking" and status()["bar"] >= 3)
    bar0 = int(drv.find_element(By.ID, "position").get_attribute("data-bar"))
    time.sleep(1.5)
    bar1 = int(drv.find_element(By.ID, "position").get_attribute("data-bar"))
    print("page bar", bar0, "->", bar1)
    assert bar1 > bar0, (bar0, bar1)
    assert drv.find_element(By.ID, "state").text == "tracking"
    # The plots and the piano roll drew something.
    for cid in ("tempoPlot", "lagPlot", "roll"):
        lit = drv.execute_script("""const c = document.getElementById(arguments[0]);
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0;
            for (let i = 3; i < d.length; i += 4) if (d[i] > 0) ++n; return n;""", cid)
        print(cid, "pixels drawn:", lit)
        assert lit > 200, (cid, lit)
    assert drv.execute_script("return window.duetFrames()") >= 20
    drv.save_screenshot(f"{art}/playing.png")
    # Hold: the violin stops; Resume: it plays on.
    drv.find_element(By.ID, "hold").click()
    s = until("hold", lambda: (lambda s: s if s["held"] else None)(status()))
    hold_live = s["live_s"]
    until("the page to show Resume", lambda: drv.find_element(By.ID, "hold").text == "Resume")
    time.sleep(1.5)
    drv.save_screenshot(f"{art}/held.png")
    drv.find_element(By.ID, "hold").click()
    s = until("resume", lambda: (lambda s: s if not s["held"] else None)(status()))
    resume_live = s["live_s"]
    time.sleep(1.0)
    # Jump to bar 3: the violin goes there and the tracker is cued there.
    box = drv.find_element(By.ID, "bar")
    box.clear(); box.send_keys("3")
    drv.find_element(By.ID, "jump").click()
    s = until("the jump", lambda: (lambda s: s if s["waiting"] or s["violin"]["bar"] <= 4 else None)(status()))
    jump_live = s["live_s"]
    until("the log line", lambda: "jump to bar 3" in text("log"))
    # The tracker, cued to bar 3, takes the violin's position there: the wait ends.
    until("the wait to end", lambda: not status()["waiting"], timeout=5)
    time.sleep(0.8)
    drv.save_screenshot(f"{art}/jumped.png")
    # A page without the token shows everything and commands nothing.
    drv.get(base + "/")
    until("the read-only page", lambda: text("conn") == "live")
    assert "read-only" in text("mode"), text("mode")
    assert not drv.find_element(By.ID, "hold").is_enabled()
    assert not drv.find_element(By.ID, "panic").is_enabled()
    drv.save_screenshot(f"{art}/read-only.png")
    json.dump({"hold": hold_live, "resume": resume_live, "jump": jump_live}, open(f"{work}/marks.json", "w"))
    with urllib.request.urlopen(base + "/api/piece", timeout=2) as r:
        open(f"{work}/piece.json", "wb").write(r.read())
    proc.wait(timeout=60)
finally:
    drv.quit()
    if proc and proc.poll() is None: proc.kill()
PY
wait $APID || fail "the animator exited with an error: $(tail -5 "$WORK/animator.err")"
python3 - "$WORK" "$SRC" <<'PY'
import csv, json, sys
w = sys.argv[1]
m = json.load(open(f"{w}/marks.json")); a = json.load(open(f"{w}/animator.json")); t = json.load(open(f"{w}/tracker.json"))
notes = [(float(r["live_s"]), float(r["ref_s"])) for r in csv.DictReader(open(f"{w}/notes.csv"))]
print("marks:", m, "notes:", len(notes)); print("animator:", a); print("tracker:", t)
# Hold stops new notes within 100 ms; resume restarts them.
held = [n for n in notes if m["hold"] + 0.1 < n[0] < m["resume"]]
assert not held, f"notes while held: {held}"
assert any(m["resume"] < n[0] < m["jump"] for n in notes), "no note between resume and the jump"
# Jump to bar 3: the next notes are bar 3's (the tracker, cued there, took the violin there).
bar3 = json.load(open(f"{w}/piece.json"))["bars"][2][1]
after = [n for n in notes if n[0] > m["jump"]]
assert after, "no violin note after the jump"
print("bar 3 at", bar3, "s; first notes after the jump (live_s, ref_s):", after[:3])
assert bar3 - 0.05 <= after[0][1] <= bar3 + 2.0, (bar3, after[:3])
assert a["commands_applied"]["hold"] == 1 and a["commands_applied"]["resume"] == 1 and a["commands_applied"]["jump"] == 1, a
assert a["console"]["commands"]["jump"] == 1 and a["cues_sent"] == 1, a
assert t["cues"]["applied"] == 1, t
print("ok: hold stopped the violin, resume restarted it, jump moved it and cued the tracker")
PY
grep -q "operator: hold at" "$WORK/animator.err" || fail "commands are not logged with their time"
ls "$ART"/*.png >/dev/null || fail "no screenshot"
pass "console in Chromium: bar advances, plots draw, hold/resume/jump act, read-only without the token"
