#!/usr/bin/env bash
# Two laptops on one machine: the tracker and the animator in two network namespaces joined by
# a veth pair, each bound to its own interface address as on stage (so --allow-network), with a
# shared key, and the fault relay in the animator's namespace. Nothing can leave the namespaces.
# Needs root (ip netns); without it the test is skipped, and if the namespaces cannot be made it
# stops at once, saying why.
source "$(dirname "$0")/lib.sh" "$@"
if [ "$(id -u)" -ne 0 ]; then echo "SKIP: network namespaces need root"; exit 77; fi
command -v ip >/dev/null || fail "no 'ip' (apt-get install iproute2)"
NT=duet-t-$$ NA=duet-a-$$ VT=duetT$$ VA=duetA$$
TRACKER_IP=10.77.$(( $$ % 250 )).1 ANIMATOR_IP=10.77.$(( $$ % 250 )).2
netns_cleanup() { ip netns del "$NT" 2>/dev/null || true; ip netns del "$NA" 2>/dev/null || true; }
trap 'cleanup; netns_cleanup' EXIT
{ ip netns add "$NT" && ip netns add "$NA" &&
  ip link add "$VT" type veth peer name "$VA" &&
  ip link set "$VT" netns "$NT" && ip link set "$VA" netns "$NA" &&
  ip -n "$NT" addr add "$TRACKER_IP/24" dev "$VT" && ip -n "$NA" addr add "$ANIMATOR_IP/24" dev "$VA" &&
  ip -n "$NT" link set "$VT" up && ip -n "$NA" link set "$VA" up &&
  ip -n "$NT" link set lo up && ip -n "$NA" link set lo up; } 2> "$WORK/ip.err" ||
  fail "cannot make the network namespaces: $(cat "$WORK/ip.err")"
pass "namespaces $NT ($TRACKER_IP) and $NA ($ANIMATOR_IP) joined by a veth pair"
in_t() { ip netns exec "$NT" "$@"; }
in_a() { ip netns exec "$NA" "$@"; }
make_piece
head -c 32 /dev/urandom | base64 > "$WORK/duet.key"

# Without --allow-network an interface address is refused, in either program.
expect_exit 2 "add --allow-network" -- in_a "$BIN/duet-animator" --bundle "$WORK/bundle" --listen "$ANIMATOR_IP:9870"
expect_exit 2 "add --allow-network" -- in_t "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --offline --send "$ANIMATOR_IP:9870"

# Unicast through the relay (10% loss, 30 ms jitter), signed.
in_a "$BIN/duet-animator" --bundle "$WORK/bundle" --listen "$ANIMATOR_IP:9870" --allow-network --key "$WORK/duet.key" \
  --notes "$WORK/notes.csv" --idle-exit 1.5 --port-file "$WORK/a.port" --quiet > "$WORK/animator.json" &
APID=$!
PIDS+=($APID)
in_a "$BIN/duet" relay --listen "$ANIMATOR_IP:9871" --forward "$ANIMATOR_IP:9870" --loss 0.1 --jitter 0.03 --seed 4 \
  --idle-exit 1.0 --port-file "$WORK/r.port" > "$WORK/relay.json" &
RPID=$!
PIDS+=($RPID)
for f in a.port r.port; do  # both bound
  for _ in $(seq 100); do [ -s "$WORK/$f" ] && break; sleep 0.1; done
  [ -s "$WORK/$f" ] || fail "$f: not listening"
done
in_t "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --send "$ANIMATOR_IP:9871" \
  --allow-network --key "$WORK/duet.key" --quiet > "$WORK/tracker.json"
wait $RPID || fail "relay failed"
wait $APID || fail "animator failed"
"$BIN/duet" eval onsets --notes "$WORK/notes.csv" --truth "$WORK/live.truth.csv" --midi "$WORK/score.mid" > "$WORK/onsets.json"

# Multicast across the veth: the tracker sends out of its interface, the animator joins on its own.
GROUP=239.255.77.$(( $$ % 200 + 20 ))
in_a "$BIN/duet-animator" --bundle "$WORK/bundle" --listen "$GROUP:9872" --multicast-if "$ANIMATOR_IP" --allow-network \
  --idle-exit 1.5 --port-file "$WORK/g.port" --quiet > "$WORK/group.json" &
GPID=$!
PIDS+=($GPID)
for _ in $(seq 100); do [ -s "$WORK/g.port" ] && break; sleep 0.1; done  # bound and joined
[ -s "$WORK/g.port" ] || fail "the multicast animator is not listening"
in_t "$BIN/duet-tracker" --bundle "$WORK/bundle" --input "$WORK/live.wav" --realtime --send "$GROUP:9872" \
  --multicast-if "$TRACKER_IP" --allow-network --quiet > "$WORK/tracker2.json"
wait $GPID || fail "the multicast animator failed"

python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
a = json.load(open(f"{w}/animator.json")); t = json.load(open(f"{w}/tracker.json")); r = json.load(open(f"{w}/relay.json"))
o = json.load(open(f"{w}/onsets.json")); g = json.load(open(f"{w}/group.json")); t2 = json.load(open(f"{w}/tracker2.json"))
print("animator:", a); print("relay:", r); print("onsets:", o); print("group:", g)
def check(cond, what):
    if not cond: sys.exit(f"FAIL: {what}")
    print("ok:", what)
check(a["rejected_by_reason"]["unauthenticated"] == 0 and a["accepted"] > 0.8 * t["packets_sent"],
      f"signed packets across the veth: {a['accepted']} of {t['packets_sent']} accepted")
check(0.05 < r["dropped"] / r["received"] < 0.15, f"the relay dropped {r['dropped']} of {r['received']}")
check(a["stale"] > 0, f"jitter reordered packets, refused as stale ({a['stale']})")
check(o["missing"] <= 2 and o["median_abs_ms"] < 60, f"the violin on time across namespaces (median {o['median_abs_ms']:.0f} ms)")
check(g["accepted"] >= t2["packets_sent"] - 5 and g["notes_started"] > 10, f"multicast across the veth: {g['accepted']} of {t2['packets_sent']}")
PY
echo "netns passed"
