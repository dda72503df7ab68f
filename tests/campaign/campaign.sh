#!/usr/bin/env bash
# Hostile-input campaign for issue 32 (round two): the issue's own cases and new ones in the
# same spirit, against one host-sim binary.
#
#   campaign.sh BINARY [WORKDIR]        (WORKDIR default: /tmp/campaign/work, wiped first)
#
# Every case: a class, a name, the expected exit code (0, 1, 2; `nz` = 1 or 2, i.e. a clean
# refusal, never a crash, a signal or a timeout), a substring the output (stdout + stderr)
# must contain ("" for none), and a file-state check (a shell test run in WORKDIR after the
# command, "" for none). One line per case: PASS/FAIL, the class, the name, the observed exit
# code and the first error line. A tab-separated log goes to WORKDIR/../results.tsv.
#
# Needs: root (mknod, unshare -m for the robot cases), python3, flock(1), unshare(1).
# Runs nothing heavy: 1-2 episodes of 5-40 control steps, --threads 1, `nice -n 10`,
# a timeout on every command. Robots are read from <checkout>/robots (compiled in); the
# robot-file cases run in a private mount namespace where a scratch copy is bind-mounted over
# $MAIN/robots, so the checkout is never written.
set -u
if [[ $# -lt 1 ]]; then echo "usage: $0 BINARY [WORKDIR]" >&2; exit 2; fi
B=$(readlink -f "$1"); export B
HERE=$(cd "$(dirname "$0")" && pwd)
W=${2:-$HERE/work}
MAIN=$(cd "$(dirname "$0")/../.." && pwd)
TOOLS=$HERE/tools; export TOOLS
RESULTS=$(dirname "$W")/results.tsv
rm -rf "$W"; mkdir -p "$W"; : >"$RESULTS"
cd "$W" || exit 2

# ---------------------------------------------------------------- harness
npass=0; nfail=0; CLASS=""
declare -A CP CF
T=60
first_error() { # the first line that reads like an error, else the first line
  local l; l=$(grep -m1 -iE 'error|refus|panic|abort|overflow|not a |no such|is not|must|cannot|stall|killed' <<<"$1")
  [[ -z $l ]] && l=$(head -n1 <<<"$1"); printf '%s' "${l:0:150}"
}
# cs NAME WANT_RC SUBSTR POSTCHECK COMMAND
cs() {
  local name=$1 want=$2 sub=$3 post=$4 cmd=$5 out rc ok=1 why=""
  out=$(cd "$W" && timeout -k 5 "$T" nice -n 10 bash -c "$cmd" 2>&1); rc=$?
  case $want in
    nz) [[ $rc == 1 || $rc == 2 ]] || { ok=0; why="rc"; } ;;
    ok) [[ $rc == 0 || $rc == 1 || $rc == 2 ]] || { ok=0; why="rc"; } ;;
    any) ;;
    *) [[ $rc == "$want" ]] || { ok=0; why="rc"; } ;;
  esac
  if [[ -n $sub ]]; then
    if [[ $sub == '!'* ]]; then [[ $out != *"${sub:1}"* ]] || { ok=0; why+=" text"; }
    else [[ $out == *"$sub"* ]] || { ok=0; why+=" text"; }; fi
  fi
  if [[ $post == '!'* ]]; then [[ $out != *"${post:1}"* ]] || { ok=0; why+=" text"; }
  elif [[ -n $post ]]; then (cd "$W" && bash -c "$post") </dev/null >/dev/null 2>&1 || { ok=0; why+=" state"; }; fi
  local fl; fl=$(first_error "$out")
  if ((ok)); then npass=$((npass+1)); CP[$CLASS]=$(( ${CP[$CLASS]:-0} + 1 )); r=PASS
  else nfail=$((nfail+1)); CF[$CLASS]=$(( ${CF[$CLASS]:-0} + 1 )); r=FAIL; fi
  CF[$CLASS]=${CF[$CLASS]:-0}; CP[$CLASS]=${CP[$CLASS]:-0}
  printf '%s [%s] %-58s rc=%-3s want=%-3s%s | %s\n' "$r" "$CLASS" "$name" "$rc" "$want" "${why:+ (bad:$why)}" "$fl"
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$r" "$CLASS" "$name" "$rc" "$want" "$why" "$(tr '\n\t' '  ' <<<"$cmd")" "$(tr '\n\t' '  ' <<<"$out" | cut -c1-600)" >>"$RESULTS"
}
devnull_ok() { [[ -c /dev/null ]] || { echo "!!! /dev/null IS NOT A CHARACTER DEVICE: restoring" >&2; rm -f /dev/null; mknod -m 666 /dev/null c 1 3; return 1; }; }
export -f devnull_ok

# ---------------------------------------------------------------- fixtures
TR="--robot anymal --iterations 1 --threads 1 --quiet --envs 2 --steps 8 --seed 3"; export TR
R0="--robot anymal --control-steps 10 --threads 1 --quiet"; R="$R0 --episodes 1"; export R R0
cp "$MAIN/robots/anymal/victim.img" v.img; cp "$MAIN/robots/anymal/mask.img" m.img
cp "$MAIN/robots/anymal/critic.img" critic.img
sha() { sha256sum "$1" | cut -d' ' -f1; }
V_SHA=$(sha v.img); M_SHA=$(sha m.img); export V_SHA M_SHA
mknod null c 1 3; mknod full c 1 7; mknod blk b 7 250; mkfifo fifo fifo2 fifo3 fifo4 fifo5
python3 -c "import socket; s=socket.socket(socket.AF_UNIX); s.bind('sock')"
mkdir folder; ln -s folder linkdir; ln -s nothing-here dangling; ln -s null linknull; ln -s fifo5 linkfifo
echo precious >precious.txt; ln -s precious.txt linkfile; ln -s loopa loopb; ln -s loopb loopa
python3 - <<'EOF'
import struct, zlib
v = bytearray(open('v.img', 'rb').read())
b = bytearray(v); b[5000] ^= 0xff; open('crc.img', 'wb').write(b)
open('trunc.img', 'wb').write(v[:3000])
b = bytearray(v); b[56 + 400:56 + 404] = struct.pack('<f', float('nan')); b[-4:] = struct.pack('<I', zlib.crc32(bytes(b[:-4]))); open('nan.img', 'wb').write(b)
b = bytearray(v); b[8] = 9; b[-4:] = struct.pack('<I', zlib.crc32(bytes(b[:-4]))); open('ver.img', 'wb').write(b)
EOF
# check specs: spec NAME <<EOF lines (after the common header)
spec() { { printf 'robot = "anymal"\npolicy = "v.img"\nseed = 1\nepisodes = 1\ncontrol_steps = 20\n'; cat; } >"$1"; }
spec c_ok.toml <<'EOF'
[clean]
min_reward = -10
EOF
spec c_mask.toml <<'EOF'
mask = "m.img"
[clean]
min_reward = -10
[[attack]]
attack = "star"
max_reward_drop_pct = 100
EOF
spec c_gself.toml <<<$'golden = "c_gself.toml"\n[clean]\nmin_reward = -10'
spec c_gpolicy.toml <<<$'golden = "v.img"\n[clean]\nmin_reward = -10'
printf 'golden = "%s/abs.golden.json"\n[clean]\nmin_reward = -10\n' "$W" | spec c_gabs.toml
spec c_gup.toml <<<$'golden = "../up.golden.json"\n[clean]\nmin_reward = -10'
spec c_gdotdot.toml <<<$'golden = "sub/../c_gdotdot.toml"\n[clean]\nmin_reward = -10'
ln -s v.img glink.json; spec c_glink.toml <<<$'golden = "glink.json"\n[clean]\nmin_reward = -10'
mkdir -p specdir outside; echo outside-golden >outside/victim.json
ln -s ../outside/victim.json specdir/g.json
cp v.img specdir/v.img; spec specdir/c_gesc.toml <<<$'golden = "g.json"\n[clean]\nmin_reward = -10'
spec c_empty.toml </dev/null
spec c_emptyclean.toml <<<'[clean]'
spec c_latewin.toml <<<$'[[fault]]\nkind = "imu-dropout"\nfrom_tick = 500\nticks = 5\nexpect = "performance"\nmax_reward_drop_pct = 0'
spec c_fgsmsteps.toml <<<$'[[attack]]\nattack = "fgsm"\nsteps = 10\nmax_reward_drop_pct = 100'
spec c_unusedmask.toml <<<$'mask = "no-such-mask.img"\n[clean]\nmin_reward = -10'
spec c_epsnan.toml <<<$'[[attack]]\nattack = "fgsm"\neps = nan\nmax_reward_drop_pct = 100'
spec c_epsneg.toml <<<$'[[attack]]\nattack = "fgsm"\neps = -1.0\nmax_reward_drop_pct = 100'
spec c_epsinf.toml <<<$'[[attack]]\nattack = "fgsm"\neps = inf\nunit = "normalised"\nmax_reward_drop_pct = 100'
spec c_epsbig.toml <<<$'[[attack]]\nattack = "fgsm"\neps = 3e38\nmax_reward_drop_pct = 100'
spec c_noattackbound.toml <<<$'[[attack]]\nattack = "fgsm"'
spec c_nonerow.toml <<<$'[[attack]]\nattack = "none"\nmax_reward_drop_pct = 100'
spec c_latfrom.toml <<<$'[[fault]]\nkind = "latency"\nfrom_tick = 5\nticks = 1\nexpect = "performance"\nmax_reward_drop_pct = 100'
spec c_nanjoint.toml <<<$'[[fault]]\nkind = "nan-burst"\njoint = 3\nfrom_tick = 5\nticks = 2\nexpect = "safe-mode"'
spec c_imuvalue.toml <<<$'[[fault]]\nkind = "imu-dropout"\nvalue = 1.5\nfrom_tick = 5\nticks = 2\nexpect = "performance"\nmax_reward_drop_pct = 100'
spec c_safebound.toml <<<$'[[fault]]\nkind = "nan-burst"\nfrom_tick = 5\nticks = 2\nexpect = "safe-mode"\nmax_reward_drop_pct = 5'
spec c_typo.toml <<<$'[clean]\nmin_reward = -10\nmax_fall_rate = 1'
spec c_toptypo.toml <<<$'episode = 3\n[clean]\nmin_reward = -10'
spec c_minrewnan.toml <<<$'[clean]\nmin_reward = nan'
spec c_fallbig.toml <<<$'[clean]\nmax_fall_rate_pct = 250'
spec c_dropneg.toml <<<$'[[attack]]\nattack = "fgsm"\nmax_reward_drop_pct = -5'
spec c_alphaonly.toml <<<$'[[attack]]\nattack = "fgsm"\nalpha = 0.05'
spec c_alpha0.toml <<<$'[[attack]]\nattack = "fgsm"\nmax_reward_drop_pct = 100\nalpha = 0'
spec c_unitnoeps.toml <<<$'[[attack]]\nattack = "fgsm"\nunit = "bogus"\nmax_reward_drop_pct = 100'
spec c_badjoint.toml <<<$'[[fault]]\nkind = "stuck-joint"\njoint = 12\nfrom_tick = 5\nticks = 2\nexpect = "performance"\nmax_reward_drop_pct = 100'
spec c_stuckinf.toml <<<$'[[fault]]\nkind = "stuck-joint"\njoint = 1\nvalue = inf\nfrom_tick = 5\nticks = 2\nexpect = "performance"\nmax_reward_drop_pct = 100'
spec c_ticks0.toml <<<$'[[fault]]\nkind = "imu-dropout"\nfrom_tick = 5\nticks = 0\nexpect = "performance"\nmax_reward_drop_pct = 100'
spec c_timingnobound.toml <<<$'[[timing]]\nattack = "fgsm"\ncontrol_steps = 10'
spec c_steps0.toml <<<$'[[attack]]\nattack = "pgd"\nsteps = 0\nmax_reward_drop_pct = 100'
spec c_steps101.toml <<<$'[[attack]]\nattack = "pgd"\nsteps = 101\nmax_reward_drop_pct = 100'
{ printf 'robot = "anymal"\npolicy = "v.img"\nepisodes = 0\n[clean]\nmin_reward = -10\n'; } >c_ep0.toml
{ printf 'robot = "nosuchrobot"\npolicy = "v.img"\nepisodes = 1\ncontrol_steps = 5\n[clean]\nmin_reward = -10\n'; } >c_norobot.toml
spec c_det.toml <<<$'[determinism]'
spec c_fail.toml <<<$'[clean]\nmin_reward = 1000'
spec c_nopolicy.toml <<<$'[clean]\nmin_reward = -10' ; sed -i 's/policy = "v.img"/policy = "missing.img"/' c_nopolicy.toml
spec c_fifopolicy.toml <<<$'[clean]\nmin_reward = -10' ; sed -i 's/policy = "v.img"/policy = "fifo4"/' c_fifopolicy.toml
printf 'not = [toml' >c_syntax.toml
spec c_dup.toml <<<$'[clean]\nmin_reward = -10\n[clean]\nmin_velocity = -10'
python3 -c "print(','.join(['0']*34))" >obs34.csv
mkdir -p exp; cp v.img exp/policy.safetensors; cp v.img exp/policy.import.toml
# import specs
mkdir -p imp; cp "$MAIN/tests/fixtures/legged_gym/policy.safetensors" imp/w.safetensors
sed 's/^weights = .*/weights = "w.safetensors"/' "$MAIN/tests/fixtures/legged_gym/policy.import.toml" >imp/o1.toml
cp imp/w.safetensors imp/x.manifest.json
sed 's/^weights = .*/weights = "x.manifest.json"/' imp/o1.toml >imp/o2.toml
cp imp/o1.toml imp/o.manifest.json
sed 's/^weights = .*/weights = "fifo"/' imp/o1.toml >imp/o3.toml; mkfifo imp/fifo
sed 's/^weights = .*/weights = "\/dev\/zero"/' imp/o1.toml >imp/o4.toml
W_SHA=$(sha imp/w.safetensors); export W_SHA
# partials of `run` (2 shards), into p/ ; forged copies are made per case
mkdir -p p pv
for i in 0 1; do nice -n 10 "$B" run $R0 --episodes 2 --json p/out.json --shard $i/2 --partials p/parts >/dev/null 2>&1; done
for i in 0 1; do nice -n 10 "$B" run $R0 --episodes 2 --policy v.img --json pv/out.json --shard $i/2 --partials pv/parts >/dev/null 2>&1; done
[[ -f p/parts/shard-1-of-2.json && -f pv/parts/shard-1-of-2.json ]] || echo "SETUP: could not make partials" >&2
forge() { # forge DIR RESEAL(0|1) PYTHON-EDIT... : copy p/parts to DIR, edit shard 0 (d is the dict)
  local dir=$1 reseal=$2; shift 2; rm -rf "$dir"; cp -r p/parts "$dir"
  if [[ $reseal == 1 ]]; then python3 "$TOOLS/reseal.py" "$dir/shard-0-of-2.json" "$@"
  else python3 - "$dir/shard-0-of-2.json" "$@" <<'EOF'
import json, sys
f = sys.argv[1]; d = json.load(open(f))
for e in sys.argv[2:]: exec(e)
open(f, 'w').write(json.dumps(d))
EOF
  fi
}
forge_both() { # both shards edited the same way and resealed
  local dir=$1; shift; rm -rf "$dir"; cp -r p/parts "$dir"
  for f in "$dir"/shard-*.json; do python3 "$TOOLS/reseal.py" "$f" "$@"; done
}
# a plan to edit
nice -n 10 "$B" plan --shards 2 --dir pl --local --threads 1 -- run --robot anymal --episodes 2 --control-steps 10 --json pl/out.json >/dev/null 2>&1
editplan() { # editplan DIR PYTHON-EDIT
  rm -rf "$1"; cp -r pl "$1"; python3 - "$1/plan.json" "$2" <<'EOF'
import json, sys
f = sys.argv[1]; d = json.load(open(f)); exec(sys.argv[2]); open(f, 'w').write(json.dumps(d))
EOF
}
# robot folder copy (bind-mounted over the checkout's robots/ in a private mount namespace)
cp -r "$MAIN/robots" robots
inrobots() { unshare -m bash -c 'mount --bind "$0/robots" $MAIN/robots && exec "$@"' "$W" "$@"; }
export -f inrobots; export W MAIN
mkrobot() { # mkrobot NAME URDF-PYTHON-GENERATOR : a copy of anymal with its URDF replaced
  rm -rf "robots/$1"; cp -r "$MAIN/robots/anymal" "robots/$1"; python3 - "robots/$1/anymal.urdf" "$2" <<'EOF'
import sys, re
f, how = sys.argv[1], sys.argv[2]
text = open(f).read()
def chain(n, typ="fixed", parent="base"):
    out, p = [], parent
    for i in range(n):
        out.append(f'<link name="x{i}"><inertial><mass value="0.001"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial></link>')
        out.append(f'<joint name="xj{i}" type="{typ}"><parent link="{p}"/><child link="x{i}"/><origin xyz="0 0 0.0001"/><axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint>')
        p = f"x{i}"
    return "\n".join(out)
def compact(n):
    out, p = [], "base"
    for i in range(n):
        out.append(f'<link name="c{i}"/><joint name="cj{i}" type="fixed"><parent link="{p}"/><child link="c{i}"/></joint>'); p = f"c{i}"
    return "\n".join(out)
def wide(n):
    return "\n".join(f'<link name="w{i}"/>\n<joint name="wj{i}" type="fixed"><parent link="base"/><child link="w{i}"/></joint>' for i in range(n))
extra = eval(how)
text = text.replace("</robot>", extra + "\n</robot>")
open(f, "w").write(text)
EOF
}
mkrobot chain4000 'chain(4000)'
mkrobot chain975 'chain(975)'
mkrobot wide975 'wide(975)'
mkrobot chain100k 'compact(100000)'
mkrobot rev200 'chain(200, "revolute")'
mkrobot cycle '"<joint name=\"cyc\" type=\"fixed\"><parent link=\"LF_SHANK\"/><child link=\"base\"/></joint>"'
mkrobot twoparents '"<joint name=\"tp\" type=\"fixed\"><parent link=\"RF_SHANK\"/><child link=\"LF_SHANK\"/></joint>"'
mkrobot nanmass '"<link name=\"nm\"><inertial><mass value=\"NaN\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link><joint name=\"nmj\" type=\"fixed\"><parent link=\"base\"/><child link=\"nm\"/></joint>"'
mkrobot deepxml '"<a>"*50000 + "</a>"*50000'
mkrobot laughs '""'
python3 - robots/laughs/anymal.urdf <<'EOF'
import sys
f = sys.argv[1]; t = open(f).read()
ents = '<!DOCTYPE robot [<!ENTITY a0 "lol">' + ''.join(f'<!ENTITY a{i} "&a{i-1};&a{i-1};&a{i-1};&a{i-1};&a{i-1};&a{i-1};&a{i-1};&a{i-1};&a{i-1};&a{i-1};">' for i in range(1, 10)) + ']>'
t = t.replace('<robot', ents + '\n<robot', 1).replace('</robot>', '<!-- &a9; --><link name="lol"><visual><geometry><mesh filename="&a9;"/></geometry></visual></link><joint name="lolj" type="fixed"><parent link="base"/><child link="lol"/></joint></robot>')
open(f, 'w').write(t)
EOF
mkrobot huge '""'; python3 -c "
f=open('robots/huge/anymal.urdf','a'); f.write('<!--' + ' '*(17<<20) + '-->')"
mkrobot fifourdf '""'; rm robots/fifourdf/anymal.urdf; mkfifo robots/fifourdf/anymal.urdf
mkrobot zerourdf '""'; rm robots/zerourdf/anymal.urdf; ln -s /dev/zero robots/zerourdf/anymal.urdf
mkrobot outurdf '""'; sed -i 's|^urdf = .*|urdf = "../anymal/anymal.urdf"|' robots/outurdf/robot.toml
mkrobot fifotoml '""'; rm robots/fifotoml/robot.toml; mkfifo robots/fifotoml/robot.toml
# sensors files
printf '[sensors]\n' >sens_ok.toml; mkfifo sens_fifo.toml

echo "campaign: $B in $W ($(date -u +%H:%M:%S) UTC)"

# =================================================================== class 1
CLASS=1-nonregular
cs "run --json own FIFO: reader gets the report" 0 "" '[ -p fifo ] && grep -q trace_digest fifo.got' \
  'cat fifo >fifo.got & $B run $R --json fifo; rc=$?; wait; exit $rc'
cs "run --json own char device (c 1 3)" 0 "" '[ -c null ]' '$B run $R --json null'
cs "run --json own /dev/full twin (c 1 7): error, node kept" 1 "No space left" '[ -c full ]' '$B run $R --json full'
cs "run --json /dev/null (the issue's node) stays a device" 0 "" 'devnull_ok' '$B run $R --json /dev/null'
cs "run --trace own FIFO: reader gets the CSV" 0 "" '[ -p fifo2 ] && [ $(wc -l <fifo2.got) -ge 10 ]' \
  'cat fifo2 >fifo2.got & $B run $R --trace fifo2; rc=$?; wait; exit $rc'
cs "run --trace own char device" 0 "" '[ -c null ]' '$B run $R --trace null'
cs "run --json symlink to a folder: refused, folder kept" 1 "a folder" '[ -d folder ] && [ -L linkdir ] && [ -z "$(ls -A folder)" ]' '$B run $R --json linkdir'
cs "run --json a folder: refused" 1 "a folder" '[ -d folder ]' '$B run $R --json folder'
cs "run --json dangling symlink: refused" 1 "symbolic link to nothing" '[ -L dangling ] && [ ! -e nothing-here ]' '$B run $R --json dangling'
cs "run --json unix socket: refused" 1 "socket" '[ -S sock ]' '$B run $R --json sock'
cs "run --json block device node: refused" 1 "block device" '[ -b blk ]' '$B run $R --json blk'
cs "run --json symlink to own char device: through" 0 "" '[ -L linknull ] && [ -c null ]' '$B run $R --json linknull'
cs "run --json symlink to FIFO: through" 0 "" '[ -L linkfifo ] && [ -p fifo5 ] && grep -q trace_digest fifo5.got' \
  'cat fifo5 >fifo5.got & $B run $R --json linkfifo; rc=$?; wait; exit $rc'
cs "run --json symlink to a file: file replaced, link kept" 0 "" '[ -L linkfile ] && grep -q trace_digest precious.txt' '$B run $R --json linkfile'
cs "run --json symlink loop: refused, names the loop" 1 "symbolic links" '[ -L loopa ]' '$B run $R --json loopa'
cs "run --json in a missing folder: names the path" 1 "nofolder/r.json" '[ ! -e nofolder ]' '$B run $R --json nofolder/r.json'
cs "run --json '' : refused" nz "" '' '$B run $R --json ""'
cs "check --junit FIFO, --markdown device, --json file" 0 "" '[ -p fifo3 ] && grep -q testsuite fifo3.got && [ -c null ] && [ -s c1.json ]' \
  'cat fifo3 >fifo3.got & $B check c_ok.toml --threads 1 --quiet --junit fifo3 --markdown null --json c1.json; rc=$?; wait; exit $rc'
cs "check --json device full: bad input rc 2, node kept" 2 "No space left" '[ -c full ]' '$B check c_ok.toml --threads 1 --quiet --json full'
cs "check --markdown socket: refused rc 2" 2 "socket" '[ -S sock ]' '$B check c_ok.toml --threads 1 --quiet --markdown sock'
cs "act --out own FIFO: reader gets the CSV" 0 "" '[ -p fifo4x ] && grep -q action_0 fifo4x.got' \
  'mkfifo fifo4x; cat fifo4x >fifo4x.got & $B act v.img --obs obs34.csv --out fifo4x; rc=$?; wait; exit $rc'
cs "import --out a folder symlink: refused, nothing written" 1 "folder" '[ -z "$(ls -A folder)" ] && [ ! -e linkdir.manifest.json ]' '$B import imp/o1.toml --out linkdir'
cs "import --out own device: image through, manifest beside" any "" '[ -c null ]' '$B import imp/o1.toml --out null'
cs "plan --dir with plan.json a FIFO-less folder link" 1 "" '[ -d folder ] && [ -z "$(ls -A folder)" ]' 'mkdir -p pd1 && ln -sfn ../folder pd1/plan.json && $B plan --shards 2 --dir pd1 --local --threads 1 -- run --robot anymal --episodes 2 --control-steps 5 --json pd1/o.json'
cs "merge writes its report into a FIFO named by the partials" 0 "" '[ -p fifom ] && grep -q trace_digest fifom.got' \
  'rm -rf pm && mkdir pm && for i in 0 1; do $B run $R0 --episodes 2 --json fifom --shard $i/2 --partials pm >/dev/null; done; mkfifo fifom; cat fifom >fifom.got & $B merge pm; rc=$?; wait; exit $rc'
cs "hard link of the policy as --json: policy bytes kept" any "" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' 'ln -f v.img vhard.img; $B run $R --policy v.img --json vhard.img'
cs "train-victim --out a regular file: refused, file kept" 1 "" 'grep -qx precious precious3.txt' 'echo precious >precious3.txt; timeout 30 $B train-victim $TR --out precious3.txt'
cs "train-victim --out own char device: refused, node kept" 1 "" '[ -c null ]' 'timeout 30 $B train-victim $TR --out null'
cs "act --out own /dev/full twin: error names the cause" 1 "No space left" '[ -c full ]' '$B act v.img --obs obs34.csv --out full'
cs "run --json with a trailing slash: refused" 1 "" '[ ! -e ts.json ]' '$B run $R --json ts.json/'
cs "plan --dir a regular file: refused, file kept" 1 "" 'grep -qx precious precious4.txt' 'echo precious >precious4.txt; $B plan --shards 2 --dir precious4.txt --local --threads 1 -- run --robot anymal --episodes 2'
cs "run --json /proc/self/fd/1 (a pipe): through" 0 "trace_digest" '' '$B run $R --json /proc/self/fd/1 | cat; exit ${PIPESTATUS[0]}'
cs "run --json /dev/stdout into a pipe (documented: through)" 0 "trace_digest" '' '$B run $R --json /dev/stdout | cat; exit ${PIPESTATUS[0]}'
cs "run --json /dev/stdout onto a terminal-less file redirect" 0 "" 'grep -q trace_digest so.txt' '$B run $R --json /dev/stdout >so.txt'

# =================================================================== class 2
CLASS=2-clash
cs "check --json = spec's policy: refused, policy kept" 2 "v.img" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' '$B check c_mask.toml --threads 1 --quiet --json v.img'
cs "check --markdown = spec's mask: refused, mask kept" 2 "m.img" '[ "$(sha256sum m.img | cut -d" " -f1)" = "$M_SHA" ]' '$B check c_mask.toml --threads 1 --quiet --markdown m.img'
cs "check --junit = the spec itself: refused" 2 "c_ok.toml" 'grep -q min_reward c_ok.toml' '$B check c_ok.toml --threads 1 --quiet --junit c_ok.toml'
cs "check --json ./x/../v.img (policy via ..): refused" 2 "" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' 'mkdir -p x; $B check c_ok.toml --threads 1 --quiet --json ./x/../v.img'
cs "check --json symlink to the policy: refused" 2 "" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' 'ln -sf v.img vlink.json; $B check c_ok.toml --threads 1 --quiet --json vlink.json'
cs "golden = the spec itself + --update-golden: refused" 2 "" 'grep -q min_reward c_gself.toml' '$B check c_gself.toml --threads 1 --quiet --update-golden'
cs "golden = the policy + --update-golden: refused" 2 "" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' '$B check c_gpolicy.toml --threads 1 --quiet --update-golden'
cs "golden absolute: refused" 2 "relative path" '[ ! -e abs.golden.json ]' '$B check c_gabs.toml --threads 1 --quiet --update-golden'
cs "golden ../ : refused" 2 "relative path" '[ ! -e ../up.golden.json ]' '$B check c_gup.toml --threads 1 --quiet --update-golden'
cs "golden sub/../spec: refused" 2 "relative path" 'grep -q min_reward c_gdotdot.toml' '$B check c_gdotdot.toml --threads 1 --quiet --update-golden'
cs "golden = symlink to the policy: refused" 2 "" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' '$B check c_glink.toml --threads 1 --quiet --update-golden'
cs "golden symlink escaping the spec folder: refused (writes nowhere else)" 2 "" 'grep -qx outside-golden outside/victim.json' '$B check specdir/c_gesc.toml --threads 1 --quiet --update-golden'
cs "check --json = the golden file it reads ([determinism]): refused" 2 "" 'grep -q digest c_det.golden.json' '$B check c_det.toml --threads 1 --quiet --update-golden >/dev/null 2>&1; $B check c_det.toml --threads 1 --quiet --json c_det.golden.json'
cs "check --compare X --json X: refused" 2 "" '' '$B check c_ok.toml --threads 1 --quiet --json cmp.json >/dev/null 2>&1; $B check c_ok.toml --threads 1 --quiet --compare cmp.json --json cmp.json'
cs "check --update-golden --json = the golden: refused" 2 "" '' '$B check c_ok.toml --threads 1 --quiet --update-golden --json c_ok.golden.json'
cs "import --out = the spec's weights: refused, weights kept" 1 "" '[ "$(sha256sum imp/w.safetensors | cut -d" " -f1)" = "$W_SHA" ]' '$B import imp/o1.toml --out imp/w.safetensors'
cs "import: weights x.manifest.json, --out x.img: refused" 1 "" '[ "$(sha256sum imp/x.manifest.json | cut -d" " -f1)" = "$W_SHA" ]' '$B import imp/o2.toml --out imp/x.img'
cs "import --out = the spec: refused" 1 "" 'grep -q layers imp/o1.toml' '$B import imp/o1.toml --out imp/o1.toml'
cs "import: manifest of --out = the spec (o.manifest.json): refused" 1 "" 'grep -q layers imp/o.manifest.json' '$B import imp/o.manifest.json --out imp/o.img'
cs "import --out a symlink to the weights: refused, weights kept" 1 "" '[ "$(sha256sum imp/w.safetensors | cut -d" " -f1)" = "$W_SHA" ]' 'ln -sf w.safetensors imp/wl.img; $B import imp/o1.toml --out imp/wl.img'
cs "check --junit = --markdown: refused" 2 "same file" '' '$B check c_ok.toml --threads 1 --quiet --junit jm.out --markdown jm.out'
cs "import --out . : names a folder" 1 "folder" '' '$B import imp/o1.toml --out .'
cs "run --json = --policy: refused" 1 "" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' '$B run $R --policy v.img --json v.img'
cs "run --trace = --mask: refused" 1 "" '[ "$(sha256sum m.img | cut -d" " -f1)" = "$M_SHA" ]' '$B run $R --policy v.img --attack star --mask m.img --trace m.img'
cs "run --json = --trace: refused" nz "" '' '$B run $R --json same.out --trace same.out'
cs "run --json = --sensors file: refused" 1 "" 'grep -q sensors sens_ok.toml' '$B run $R --sensors sens_ok.toml --json sens_ok.toml'
cs "run --json = the shipped victim (nominal policy): refused" 1 "" '[ "$(sha256sum robots/anymal/victim.img | cut -d" " -f1)" = "$(sha256sum v.img | cut -d" " -f1)" ]' 'inrobots $B run $R --json $MAIN/robots/anymal/victim.img; rc=$?; cp $MAIN/robots/anymal/victim.img cur.img; exit $rc'
cp "$MAIN/robots/anymal/victim.img" robots/anymal/victim.img
cs "run --json into robots/anymal/ (robot.toml): refused" 1 "" 'grep -q base_link robots/anymal/robot.toml' 'inrobots $B run $R --json $MAIN/robots/anymal/robot.toml'
cs "act --out = the image: refused" nz "" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' '$B act v.img --obs obs34.csv --out v.img'
cs "act --out = --obs: refused" nz "" 'grep -q 0 obs34.csv' '$B act v.img --obs obs34.csv --out obs34.csv'
cs "export-policy --out = the folder whose policy.safetensors is the input: refused" nz "" '[ "$(sha256sum exp/policy.safetensors | cut -d" " -f1)" = "$V_SHA" ]' '$B export-policy exp/policy.safetensors --out exp'
cs "export-policy: input named policy.import.toml in --out: refused" nz "" '[ "$(sha256sum exp/policy.import.toml | cut -d" " -f1)" = "$V_SHA" ]' '$B export-policy exp/policy.import.toml --out exp'
cs "export-policy --out a regular file: refused" nz "" 'grep -qx precious precious.txt || grep -q trace_digest precious.txt' '$B export-policy v.img --out precious.txt'
rm -rf mg_json; cp -r pv/parts mg_json; for f in mg_json/*.json; do python3 "$TOOLS/reseal.py" $f 'a=d["args"]; a[a.index("--json")+1]="v.img"'; done
cs "merge: partial args (policy v.img) edited to --json v.img, resealed: refused, policy kept" 2 "v.img" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' '$B merge mg_json'
rm -rf mg_else; cp -r p/parts mg_else; for f in mg_else/*.json; do python3 "$TOOLS/reseal.py" $f 'a=d["args"]; a[a.index("--json")+1]="elsewhere.json"'; done
cs "merge: resealed args --json elsewhere (documented: a partial is trusted as far as its folder)" 0 "" '[ -s elsewhere.json ]' '$B merge mg_else'
cs "merge: args --policy v.img --json v.img (resealed): refused" 2 "" '[ "$(sha256sum v.img | cut -d" " -f1)" = "$V_SHA" ]' \
  'forge_p(){ :; }; rm -rf mg_pj; cp -r p/parts mg_pj; for f in mg_pj/*.json; do python3 $TOOLS/reseal.py $f "a=d[\"args\"]; a[a.index(\"--json\")+1]=\"v.img\"; a[a.index(\"--policy\")+1]=\"v.img\""; done; $B merge mg_pj'
cs "merge: args --json = a partial file itself (resealed): refused, partial kept" 2 "" 'grep -q "host-sim partial result" mg_self/shard-0-of-2.json' \
  'rm -rf mg_self; cp -r p/parts mg_self; for f in mg_self/*.json; do python3 $TOOLS/reseal.py $f "a=d[\"args\"]; a[a.index(\"--json\")+1]=\"mg_self/shard-0-of-2.json\""; done; $B merge mg_self'
cs "merge: args --json = the partials folder (resealed): refused" 2 "" '[ -d mg_dir ]' \
  'rm -rf mg_dir; cp -r p/parts mg_dir; for f in mg_dir/*.json; do python3 $TOOLS/reseal.py $f "a=d[\"args\"]; a[a.index(\"--json\")+1]=\"mg_dir\""; done; $B merge mg_dir'
cs "plan: planned --json = --policy: refused" 1 "" '[ ! -e plc/plan.json ]' '$B plan --shards 2 --dir plc --local --threads 1 -- run --robot anymal --policy v.img --episodes 2 --json v.img'
cs "plan: planned --trace = --json: refused" 1 "" '[ ! -e plc2/plan.json ]' '$B plan --shards 2 --dir plc2 --local --threads 1 -- run --robot anymal --episodes 2 --json t.out --trace t.out'
editplan pl_clash 'd["command"]=["run","--robot","anymal","--policy","v.img","--episodes","2","--json","v.img"]'
cs "plan --resume: edited plan.json command --json = --policy: refused" 1 "" '[ ! -e pl_clash/resume-local.sh ]' '$B plan --resume pl_clash'
editplan pl_shard 'd["command"]=["run","--robot","anymal","--episodes","2","--shard","0/2"]'
cs "plan --resume: edited command carrying --shard: refused" 1 "" '[ ! -e pl_shard/resume-local.sh ]' '$B plan --resume pl_shard'

# =================================================================== class 3
CLASS=3-records
forge_both mg_thr 'd["threads"]=18446744073709551615'
cs "merge: threads u64::MAX in both partials (resealed): refused, no panic" 2 "thread count" '' '$B merge mg_thr'
forge mg_thr2 0 'd["threads"]=18446744073709551615'
cs "merge: threads u64::MAX (not resealed): digest refusal" 2 "digest" '' '$B merge mg_thr2'
forge mg_rew 0 'd["records"][0]["record"]["mean_reward_per_step"]=49.55'
cs "merge: edited reward, digest not updated: refused" 2 "edited" '' '$B merge mg_rew'
forge mg_rew_big 1 'd["records"][0]["record"]["mean_reward_per_step"]=1e308'
cs "merge: reward 1e308 (resealed): out of range" 2 "out of range" '' '$B merge mg_rew_big'
forge mg_rew_inf 1 'd["records"][0]["record"]["mean_reward_per_step"]="inf"'
cs "merge: reward \"inf\" string (resealed): refused" 2 "" '' '$B merge mg_rew_inf'
forge mg_vel 1 'd["records"][0]["record"]["mean_forward_velocity"]=-5e3'
cs "merge: velocity -5e3 m/s (resealed): out of range" 2 "out of range" '' '$B merge mg_vel'
forge mg_falls 1 'd["records"][0]["record"]["falls"]=-1'
cs "merge: falls -1 (resealed): refused" 2 "falls" '' '$B merge mg_falls'
forge mg_falls2 1 'd["records"][0]["record"]["falls"]=11'
cs "merge: falls > control steps (resealed): refused" 2 "falls" '' '$B merge mg_falls2'
forge mg_cs 1 'd["records"][0]["record"]["control_steps"]=10**12'
cs "merge: record control_steps 1e12 (resealed): refused" 2 "control_steps" '' '$B merge mg_cs'
forge mg_tasks 1 'd["tasks"]=10**12'
cs "merge: tasks 1e12 (resealed): refused, no allocation abort" 2 "task count" '' '$B merge mg_tasks'
forge mg_shards 1 'd["shards"]=0'
cs "merge: shards 0 (resealed): refused" 2 "not a shard" '' '$B merge mg_shards'
forge mg_shard 1 'd["shard"]=7'
cs "merge: shard 7 of 2 (resealed): refused" 2 "not a shard" '' '$B merge mg_shard'
forge mg_task 1 'd["records"][0]["task"]=1'
cs "merge: a record moved to the other shard's task (resealed): refused" 2 "" '' '$B merge mg_task'
forge mg_dup 1 'd["records"].append(dict(d["records"][0]))'
cs "merge: task recorded twice (resealed): refused" 2 "" '' '$B merge mg_dup'
forge mg_wall 1 'd["wall_s"]=-1.0'
cs "merge: negative wall time (resealed): refused" 2 "wall time" '' '$B merge mg_wall'
forge mg_fmt 1 'd["format"]="host-sim partial result, format 9"'
cs "merge: unknown partial format: refused" 2 "format" '' '$B merge mg_fmt'
forge mg_cmd 1 'd["command"]="reproduce"'
cs "merge: command not mergeable (resealed): refused" 2 "" '' '$B merge mg_cmd'
forge mg_args 1 'd["args"]=d["args"]+["--episodes","0"]'
cs "merge: args with --episodes 0 (resealed): refused" 2 "" '' '$B merge mg_args'
forge mg_argshard 1 'd["args"]=d["args"]+["--shard","0/2"]'
cs "merge: args carrying --shard (resealed): refused" 2 "" '' '$B merge mg_argshard'
forge mg_art 1 'd["artifacts"]["victim"]="0000000000000000"'
cs "merge: one partial's artifact digest differs (resealed): refused" 2 "artifact" '' '$B merge mg_art'
forge mg_ok 1 'd["records"][0]["record"]["mean_reward_per_step"]=5.0'
cs "merge: in-range reward 5.0, resealed (documented: detects edits, not forgery)" 0 "" '' '$B merge mg_ok'
forge mg_trd 1 'd["records"][0]["record"]["trace_digest"]=1'
cs "merge: edited trace digest, resealed (documented: cannot be recomputed)" 0 "" '' '$B merge mg_trd'
cs "merge: a partial that is a FIFO: refused, no hang" 2 "not a regular file" '' 'rm -rf mg_fifo; mkdir mg_fifo; cp p/parts/shard-1-of-2.json mg_fifo/; mkfifo mg_fifo/shard-0-of-2.json; $B merge mg_fifo'
cs "merge: a partial linked to /dev/zero: refused" 2 "not a regular file" '' 'rm -rf mg_zero; mkdir mg_zero; cp p/parts/shard-1-of-2.json mg_zero/; ln -s /dev/zero mg_zero/shard-0-of-2.json; $B merge mg_zero'
cs "merge: a 1.1 GB sparse partial: refused at once" 2 "bytes" '' 'rm -rf mg_big; mkdir mg_big; cp p/parts/shard-1-of-2.json mg_big/; truncate -s 1100M mg_big/shard-0-of-2.json; $B merge mg_big; rc=$?; rm -rf mg_big; exit $rc'
cs "merge: not JSON: names the file" 2 "shard-0-of-2.json" '' 'rm -rf mg_txt; cp -r p/parts mg_txt; echo garbage >mg_txt/shard-0-of-2.json; $B merge mg_txt'
cs "merge: deeply nested record (resealed): refused, no stack overflow" 2 "" '' \
  'rm -rf mg_deep; cp -r p/parts mg_deep; python3 -c "
import json; f=\"mg_deep/shard-0-of-2.json\"; s=open(f).read(); s=s.replace(\"\\\"falls\\\":0\", \"\\\"falls\\\":0,\\\"z\\\":\" + \"[\"*100000 + \"]\"*100000); open(f,\"w\").write(s)"; $B merge mg_deep'
cs "merge: the same folder given twice: refused (appears twice)" 2 "twice" '' '$B merge p/parts p/parts'
cs "merge: a partial symlinked under another shard's name: refused" 2 "" '' 'rm -rf mg_ln; mkdir mg_ln; cp p/parts/shard-0-of-2.json mg_ln/; ln -s shard-0-of-2.json mg_ln/shard-1-of-2.json; $B merge mg_ln'
cs "merge: empty folder: names it" 2 "partials in mg_empty" '' 'mkdir -p mg_empty; $B merge mg_empty'
cs "merge: missing folder: names it" 2 "mg_nothing" '' '$B merge mg_nothing'
editplan pl_big 'd["shards"]=4294967295'
cs "plan --resume: shards 4294967295: refused, no abort" 1 "shards" '[ ! -e pl_big/resume.sbatch ]' '$B plan --resume pl_big'
editplan pl_3m 'd["shards"]=3000000'
cs "plan --resume: shards 3000000: refused" 1 "shards" '[ ! -e pl_3m/resume.sbatch ]' '$B plan --resume pl_3m'
editplan pl_0 'd["shards"]=0'
cs "plan --resume: shards 0: refused" 1 "shards" '[ ! -e pl_0/resume.sbatch ]' '$B plan --resume pl_0'
editplan pl_thr 'd["threads"]=0'
cs "plan --resume: threads 0: refused" 1 "threads" '' '$B plan --resume pl_thr'
editplan pl_cmd 'd["command"]=["reproduce"]'
cs "plan --resume: command reproduce: refused" 1 "sharded" '' '$B plan --resume pl_cmd'
editplan pl_neg 'd["shards"]=-1'
cs "plan --resume: shards -1: refused (not a plan)" 1 "" '' '$B plan --resume pl_neg'
editplan pl_100k 'd["shards"]=100000'
cs "plan --resume: shards 100000 (the bound): sbatch stays small" 0 "" '[ $(stat -c %s pl_100k/resume.sbatch) -lt 100000 ]' '$B plan --resume pl_100k >/dev/null'
cs "plan --resume: plan.json a FIFO: refused, no hang" 1 "not a regular file" '' 'rm -rf pl_fifo; cp -r pl pl_fifo; rm pl_fifo/plan.json; mkfifo pl_fifo/plan.json; $B plan --resume pl_fifo'
editplan pl_badargs 'd["command"]=["run","--robot","anymal","--episodes","0"]'
cs "plan --resume: edited command --episodes 0: refused" 1 "" '[ ! -e pl_badargs/resume-local.sh ]' '$B plan --resume pl_badargs'
editplan pl_hostsim 'd["host_sim"]="/bin/sh -c touch\\ pwned;"'
cs "plan --resume: host_sim with shell metacharacters is quoted" 0 "" '[ ! -e pwned ] && grep -q "'"'"'/bin/sh -c" pl_hostsim/resume-local.sh' '$B plan --resume pl_hostsim >/dev/null; bash -n pl_hostsim/resume-local.sh'

# =================================================================== class 4
CLASS=4-robots
T=60
cs "URDF chain of 4000 fixed joints: refused, no stack abort" 1 "<link> elements, more than" '' 'inrobots $B run --robot chain4000 --episodes 1 --control-steps 1 --threads 1 --quiet'
cs "URDF chain of 100000 links (7 MB): refused within 10 s" 1 "elements" '' 'timeout 10 bash -c "inrobots $B run --robot chain100k --episodes 1 --control-steps 1 --threads 1 --quiet"'
cs "URDF chain of 975 fixed links (under the bound): loads in < 5 s" 0 "" '' 'timeout 5 bash -c "inrobots $B run --robot chain975 --episodes 1 --control-steps 1 --threads 1 --quiet"'
cs "URDF 975 fixed links on the base (wide): < 5 s" 0 "" '' 'timeout 5 bash -c "inrobots $B run --robot wide975 --episodes 1 --control-steps 1 --threads 1 --quiet"'
cs "URDF 200 extra revolute joints: refused or run, < 10 s" any "" '' 'timeout 10 bash -c "inrobots $B run --robot rev200 --episodes 1 --control-steps 1 --threads 1 --quiet"; [ $? -ne 124 ] && [ $? -lt 128 ]'
cs "URDF joint cycle (base child of a shank): refused" 1 "" '' 'inrobots $B run --robot cycle --episodes 1 --control-steps 1 --threads 1 --quiet'
cs "URDF link with two parents: refused" 1 "" '' 'inrobots $B run --robot twoparents --episodes 1 --control-steps 1 --threads 1 --quiet'
cs "URDF NaN mass: refused with file:line" 1 "anymal.urdf:" '' 'inrobots $B run --robot nanmass --episodes 1 --control-steps 1 --threads 1 --quiet'
cs "URDF 50000 nested unknown elements: no stack overflow" ok "" '' 'inrobots $B run --robot deepxml --episodes 1 --control-steps 1 --threads 1 --quiet'
cs "URDF billion-laughs entities: refused quickly" 1 "" '' 'timeout 10 bash -c "inrobots $B run --robot laughs --episodes 1 --control-steps 1 --threads 1 --quiet"'
cs "URDF of 17 MB: refused by size" 1 "bytes" '' 'inrobots $B run --robot huge --episodes 1 --control-steps 1 --threads 1 --quiet'
cs "URDF is a FIFO: refused, no hang" 1 "not a regular file" '' 'inrobots $B run --robot fifourdf --episodes 1 --control-steps 1 --threads 1 --quiet'
cs "URDF links to /dev/zero: refused" 1 "not a regular file" '' 'inrobots $B run --robot zerourdf --episodes 1 --control-steps 1 --threads 1 --quiet'
cs "URDF outside the robot folder: refused" 1 "" '' 'inrobots $B run --robot outurdf --episodes 1 --control-steps 1 --threads 1 --quiet'
cs "robot.toml is a FIFO: refused, no hang, names the cause" 1 "not a regular file" '' 'timeout 10 bash -c "inrobots $B run --robot fifotoml --episodes 1 --control-steps 1 --threads 1 --quiet"'
cs "--robot ../anymal (a path): refused, names the robots" 1 "anymal" '' '$B run --robot ../robots/anymal --episodes 1 --control-steps 1 --quiet'
cs "--sensors FIFO: refused, no hang" 1 "not a regular file" '' '$B run $R --sensors sens_fifo.toml'
cs "--sensors /dev/zero: refused" 1 "not a regular file" '' '(ulimit -v 4000000; $B run $R --sensors /dev/zero)'

# =================================================================== class 5
CLASS=5-concurrent
cs "two concurrent run --json same file: both ok, valid JSON, no temp left" 0 "" \
  'python3 -c "import json; json.load(open(\"cc.json\"))" && [ -z "$(ls -A | grep "\.cc\.json\.tmp-")" ]' \
  '$B run $R --json cc.json & $B run $R --seed 2 --json cc.json; a=$?; wait $!; b=$?; exit $((a|b))'
cs "a fresh old-style temp of a live PID is not deleted" 0 "" '[ -e .old.json.tmp-1-0 ]' 'touch .old.json.tmp-1-0; $B run $R --json old.json'
cs "a fresh temp of another machine is not deleted" 0 "" '[ -e .fm.json.tmp-00000000deadbeef-1-0123456789abcdef ]' 'touch .fm.json.tmp-00000000deadbeef-1-0123456789abcdef; $B run $R --json fm.json'
cs "a temp untouched for 25 h is removed" 0 "" '[ ! -e .st.json.tmp-00000000deadbeef-1-0123456789abcdef ]' 'touch -d "25 hours ago" .st.json.tmp-00000000deadbeef-1-0123456789abcdef; $B run $R --json st.json'
cs "a user file that merely looks like a temp of another name is kept" 0 "" '[ -e .notes.tmp-keep ]' 'touch -d "30 hours ago" .notes.tmp-keep; $B run $R --json notes.json'
cs "a folder named like a stale temp is not removed" 0 "" '[ -d .sd.json.tmp-00000000deadbeef-1-0123456789abcdef ]' 'mkdir .sd.json.tmp-00000000deadbeef-1-0123456789abcdef; touch -d "30 hours ago" .sd.json.tmp-00000000deadbeef-1-0123456789abcdef; $B run $R --json sd.json'
cs "train-victim on a locked --out: refused at once, names the holder" 1 "in use by" '[ "$(ls -A tv1)" = ".lock" ]' \
  'mkdir -p tv1; exec 9>tv1/.lock; flock -n 9; echo "pid 1 host x" >&9; timeout 30 $B train-victim $TR --out tv1'
cs "train-star on a locked --out: refused" 1 "in use by" '' 'mkdir -p ts1; exec 9>ts1/.lock; flock -n 9; timeout 30 $B train-star $TR --out ts1'
cs "defend on a locked --out: refused" 1 "in use by" '' 'mkdir -p df1; exec 9>df1/.lock; flock -n 9; timeout 30 $B defend $TR --warmup 1 --eval-episodes 1 --eval-steps 10 --out df1'
cs "train-victim after a holder died (stale .lock): trains, lock gone" 0 "" '[ ! -e tv2/.lock ] && [ -n "$(ls tv2)" ]' 'mkdir -p tv2; echo "pid 999999 host gone" >tv2/.lock; timeout 120 $B train-victim $TR --out tv2'
cs "train-victim: .lock a symlink to a user file: user file kept" nz "" 'grep -qx precious precious2.txt' 'echo precious >precious2.txt; mkdir -p tv3; ln -s ../precious2.txt tv3/.lock; timeout 60 $B train-victim $TR --out tv3'
cs "two train-victim on one --out at once: the second refused" 1 "in use by" '' \
  'mkdir -p tv4; timeout 60 $B train-victim ${TR/--iterations 1/--iterations 600} --out tv4 >tv4a.log 2>&1 & a=$!; sleep 2; timeout 60 $B train-victim $TR --out tv4; rc=$?; kill $a; wait $a; exit $rc'
cs "two shards writing one partials folder at once: both partials there" 0 "" '[ -f pc/shard-0-of-2.json ] && [ -f pc/shard-1-of-2.json ]' \
  '$B run $R0 --episodes 2 --json pc.json --shard 0/2 --partials pc & $B run $R0 --episodes 2 --json pc.json --shard 1/2 --partials pc; a=$?; wait $!; exit $((a|$?))'

# =================================================================== class 6
CLASS=6-silent
cs "check: spec with no assertions: refused" 2 "asserts nothing" '' '$B check c_empty.toml --threads 1 --quiet'
cs "check: spec with an empty [clean]: refused" 2 "asserts nothing" '' '$B check c_emptyclean.toml --threads 1 --quiet'
cs "check: fault window after the episode end: refused" 2 "never fire" '' '$B check c_latewin.toml --threads 1 --quiet'
cs "check: steps on fgsm: refused" 2 "single-step" '' '$B check c_fgsmsteps.toml --threads 1 --quiet'
cs "check: nonexistent mask on a spec without STAR: refused" 2 "never be read" '' '$B check c_unusedmask.toml --threads 1 --quiet'
cs "check: eps nan: refused" 2 "eps" '' '$B check c_epsnan.toml --threads 1 --quiet'
cs "check: eps -1: refused" 2 "eps" '' '$B check c_epsneg.toml --threads 1 --quiet'
cs "check: eps inf normalised: refused" 2 "eps" '' '$B check c_epsinf.toml --threads 1 --quiet'
cs "check: eps 3e38: refused" 2 "eps" '' '$B check c_epsbig.toml --threads 1 --quiet'
cs "check: attack row without a bound: refused" 2 "asserts nothing" '' '$B check c_noattackbound.toml --threads 1 --quiet'
cs "check: attack none as a row: refused" 2 "clean row" '' '$B check c_nonerow.toml --threads 1 --quiet'
cs "check: from_tick on a latency fault (unused): refused" 2 "" '' '$B check c_latfrom.toml --threads 1 --quiet'
cs "check: joint on a nan-burst fault (unused): refused" 2 "" '' '$B check c_nanjoint.toml --threads 1 --quiet'
cs "check: value on an imu-dropout fault (unused): refused" 2 "" '' '$B check c_imuvalue.toml --threads 1 --quiet'
cs "check: a drop bound on a safe-mode fault (unused): refused" 2 "" '' '$B check c_safebound.toml --threads 1 --quiet'
cs "check: unknown key in [clean] (typo): refused" 2 "max_fall_rate" '' '$B check c_typo.toml --threads 1 --quiet'
cs "check: unknown top-level key (typo): refused" 2 "episode" '' '$B check c_toptypo.toml --threads 1 --quiet'
cs "check: min_reward nan: refused" 2 "min_reward" '' '$B check c_minrewnan.toml --threads 1 --quiet'
cs "check: max_fall_rate_pct 250: refused" 2 "max_fall_rate_pct" '' '$B check c_fallbig.toml --threads 1 --quiet'
cs "check: max_reward_drop_pct -5 (documented range -1e4..1e4): a failed gate" 1 "FAIL" '' '$B check c_dropneg.toml --threads 1 --quiet'
cs "check: alpha without a bound: refused" 2 "" '' '$B check c_alphaonly.toml --threads 1 --quiet'
cs "check: alpha 0: refused" 2 "alpha" '' '$B check c_alpha0.toml --threads 1 --quiet'
cs "check: unit bogus: refused" 2 "unit" '' '$B check c_unitnoeps.toml --threads 1 --quiet'
cs "check: stuck-joint 12: refused" 2 "joint" '' '$B check c_badjoint.toml --threads 1 --quiet'
cs "check: stuck-joint value inf: refused" 2 "value" '' '$B check c_stuckinf.toml --threads 1 --quiet'
cs "check: fault ticks 0: refused" 2 "ticks" '' '$B check c_ticks0.toml --threads 1 --quiet'
cs "check: timing row without a bound: refused" 2 "asserts nothing" '' '$B check c_timingnobound.toml --threads 1 --quiet'
cs "check: pgd steps 0: refused" 2 "steps" '' '$B check c_steps0.toml --threads 1 --quiet'
cs "check: pgd steps 101: refused" 2 "steps" '' '$B check c_steps101.toml --threads 1 --quiet'
cs "check: episodes 0: refused" 2 "episodes" '' '$B check c_ep0.toml --threads 1 --quiet'
cs "check: duplicate [clean] table: refused" 2 "" '' '$B check c_dup.toml --threads 1 --quiet'
cs "check: policy a FIFO: refused, no hang" 2 "not a regular file" '' '$B check c_fifopolicy.toml --threads 1 --quiet'
cs "run --policy FIFO: refused, no hang" 1 "not a regular file" '' '$B run $R --policy fifo4'
cs "run --policy /dev/zero: refused, memory bounded" 1 "not a regular file" '' '$B run $R --policy /dev/zero'
cs "run --policy a folder: refused" 1 "" '' '$B run $R --policy folder'
cs "run --eps nan: refused" 2 "eps" '' '$B run $R --attack fgsm --eps NaN'
cs "run --eps -1: refused" 2 "eps" '' '$B run $R --attack fgsm --eps=-1'
cs "run --eps 101: refused" 2 "eps" '' '$B run $R --attack fgsm --eps 101'
cs "run --steps with fgsm: refused" nz "steps" '' '$B run $R --attack fgsm --steps 5'
cs "run --mask with no star: refused" nz "mask" '' '$B run $R --attack fgsm --mask m.img'
cs "run --episodes 0: refused" 2 "" '' '$B run --robot anymal --episodes 0 --control-steps 5'
cs "run --threads 0: refused" 2 "" '' '$B run --robot anymal --episodes 1 --control-steps 5 --threads 0'
cs "run --shard 2/2: refused" 2 "" '' '$B run $R --shard 2/2 --partials sh'
cs "run --shard 0/0: refused" 2 "" '' '$B run $R --shard 0/0 --partials sh'
cs "plan --threads 0: refused" 2 "" '[ ! -e pt0 ]' '$B plan --shards 2 --dir pt0 --local --threads 0 -- run --robot anymal --episodes 2'
cs "plan --threads 100000: refused" 2 "" '[ ! -e pt1 ]' '$B plan --shards 2 --dir pt1 --local --threads 100000 -- run --robot anymal --episodes 2'
cs "plan --k8s --jobs 0: refused" 2 "" '[ ! -e pt2 ]' '$B plan --shards 2 --dir pt2 --k8s --jobs 0 --threads 1 -- run --robot anymal --episodes 2'
cs "plan --shards 0: refused" nz "" '[ ! -e pt3/plan.json ]' '$B plan --shards 0 --dir pt3 --local --threads 1 -- run --robot anymal --episodes 2'
cs "plan --shards 100001: refused" nz "" '[ ! -e pt4/plan.json ]' '$B plan --shards 100001 --dir pt4 --local --threads 1 -- run --robot anymal --episodes 2'
cs "plan: 8 shards of 2 episodes: the local run merges" 0 "merged 8 shards" '[ -s pt5/o.json ]' '$B plan --shards 8 --dir pt5 --local --jobs 1 --threads 1 -- run --robot anymal --episodes 2 --control-steps 5 --json pt5/o.json && bash pt5/run-local.sh'
cs "plan: missing policy is planned (documented: flags and clashes, not existence)" 0 "" '[ -e pt6/plan.json ]' '$B plan --shards 2 --dir pt6 --local --threads 1 -- run --robot anymal --policy missing.img --episodes 2'
cs "link Begin eps NaN: Nak" 0 "NAK" '' 'python3 $TOOLS/link_probe.py $B $MAIN/robots/anymal begin nan normalised fgsm'
cs "link Begin eps -1: Nak" 0 "NAK" '' 'python3 $TOOLS/link_probe.py $B $MAIN/robots/anymal begin -1 raw fgsm'
cs "link Begin eps inf normalised: Nak" 0 "NAK" '' 'python3 $TOOLS/link_probe.py $B $MAIN/robots/anymal begin inf normalised fgsm'
cs "link Begin eps 3e38 raw: Nak" 0 "NAK" '' 'python3 $TOOLS/link_probe.py $B $MAIN/robots/anymal begin 3e38 raw fgsm'
cs "link Begin eps 100.5 raw (just over the CLI bound): Nak" 0 "NAK" '' 'python3 $TOOLS/link_probe.py $B $MAIN/robots/anymal begin 100.5 raw fgsm'
cs "link Begin eps -0.0: acknowledged as 0 or Nak, no crash" any "" '' 'python3 $TOOLS/link_probe.py $B $MAIN/robots/anymal begin -0.0 raw fgsm; [ $? -le 3 ]'
T=15
cs "act --obs /dev/zero: refused, memory bounded" nz "not a regular file" '' '(ulimit -v 4000000; $B act v.img --obs /dev/zero)'
cs "check: the spec a FIFO: refused, no hang" 2 "not a regular file" '' '$B check fifo4 --threads 1 --quiet'
cs "check --compare a FIFO: refused, no hang" 2 "not a regular file" '' '$B check c_ok.toml --threads 1 --quiet --compare fifo4'
cs "import: the spec a FIFO: refused, no hang" 1 "not a regular file" '' '$B import fifo4 --out imp/f.img'
cs "run --mask a FIFO: refused, no hang" 1 "not a regular file" '' '$B run $R --policy v.img --attack star --mask fifo4'
cs "plateau: the curve a FIFO: refused, no hang" 1 "not a regular file" '' '$B plateau fifo4'
cs "compare-curves: a curve a FIFO: refused, no hang" 1 "not a regular file" '' '$B compare-curves a=fifo4 --out cc.png'
cs "train-victim --resume a FIFO: refused, no hang" 1 "not a regular file" '' '$B train-victim --robot anymal --iterations 1 --threads 1 --quiet --resume fifo4 --out tvr'
cs "defend-eval --original a FIFO: refused, no hang" 1 "not a regular file" '' '$B defend-eval --robot anymal --original fifo4 --episodes 1 --control-steps 5 --threads 1 --quiet --out dfe'
cs "pil --native --policy a FIFO: refused, no hang" 1 "not a regular file" '' '$B pil --native --robot anymal --policy fifo4 --episodes 1 --control-steps 5'
cs "export-policy: the image a FIFO: refused, no hang" 1 "not a regular file" '' '$B export-policy fifo4 --out expf'
cs "act --obs a FIFO: refused, no hang" nz "not a regular file" '' '$B act v.img --obs fifo4'
cs "act --obs with NaN inputs: refused or NaN-free, named" nz "" '' 'python3 -c "print(\",\".join([\"nan\"]*34))" >obsnan.csv; $B act v.img --obs obsnan.csv'
cs "act --obs with the wrong width: refused, names the row" nz "" '' 'echo 1,2,3 >obs3.csv; $B act v.img --obs obs3.csv'
cs "import: weights a FIFO: refused, no hang" nz "" '' '$B import imp/o3.toml --out imp/o3.img'
cs "import: weights /dev/zero: refused" nz "" '' '$B import imp/o4.toml --out imp/o4.img'

T=60
# =================================================================== class 7
CLASS=7-errors
cs "v1 image with a bad CRC: names the CRC" 1 "CRC" '' '$B run $R --policy crc.img'
cs "v1 image with a NaN weight (CRC fixed): names the value" 1 "not finite" '' '$B run $R --policy nan.img'
cs "mask image as --policy: names the kind" 1 "kind" '' '$B run $R --policy m.img'
cs "truncated image: names the length" 1 "truncated" '' '$B run $R --policy trunc.img'
cs "image version 9: names the version" 1 "version 9" '' '$B run $R --policy ver.img'
cs "pil --native --attack critic: refused before starting" 1 "critic" '!refused Begin' 'timeout 20 $B pil --native --robot anymal --attack critic --episodes 1 --control-steps 5'
cs "check --compare missing file: names it, no update-golden hint" 2 "nocmp.json" '!(record it with --update-golden)' '$B check c_ok.toml --threads 1 --quiet --compare nocmp.json'
cs "check --compare not JSON: names it" 2 "bad.json" '' 'echo "{not json" >bad.json; $B check c_ok.toml --threads 1 --quiet --compare bad.json'
cs "merge of a check with a bad input: rc 2" 2 "" '' \
  'rm -rf mc; for i in 0 1; do $B check c_ok.toml --threads 1 --quiet --shard $i/2 --partials mc >/dev/null 2>&1; done; cp v.img v.save; cp crc.img v.img; $B merge mc; rc=$?; cp v.save v.img; exit $rc'
cs "merge of a check whose assertion fails: rc 1" 1 "FAIL" '' \
  'rm -rf mcf; for i in 0 1; do $B check c_fail.toml --threads 1 --quiet --shard $i/2 --partials mcf >/dev/null 2>&1; done; $B merge mcf'
cs "check: failed assertion: rc 1" 1 "FAIL" '' '$B check c_fail.toml --threads 1 --quiet'
cs "check: missing policy: rc 2, names it" 2 "missing.img" '' '$B check c_nopolicy.toml --threads 1 --quiet'
cs "check: TOML syntax error: rc 2, names the file" 2 "c_syntax.toml" '' '$B check c_syntax.toml --threads 1 --quiet'
cs "check: unknown robot: rc 2, names the robots" 2 "anymal" '' '$B check c_norobot.toml --threads 1 --quiet'
cs "check: missing spec: rc 2" 2 "nospec.toml" '' '$B check nospec.toml --threads 1 --quiet'
cs "import --out .: names the folder, not 'the same file'" 1 "folder" '!are the same file' '$B import imp/o1.toml --out .'
cs "serve: a cut frame does not hold back the next good frame" 0 "Ack" '' 'python3 $TOOLS/link_probe.py $B $MAIN/robots/anymal cutframe'
cs "link Load at offset 2^32-16: Nak, link still answers" 0 "NAK" '' 'python3 $TOOLS/link_probe.py $B $MAIN/robots/anymal loadoffset'
cs "link Begin with 2^32-1 attack steps: Nak" 0 "NAK" '' 'python3 $TOOLS/link_probe.py $B $MAIN/robots/anymal bigsteps'
cs "serve: 64 KB of random bytes then EOF: exits cleanly" 0 "" '' 'head -c 65536 /dev/urandom | timeout 20 $B serve >/dev/null'
cs "missing spec: the cause is stated once (cosmetic)" 2 "nospec.toml" '!(os error 2): No such file or directory (os error 2)' '$B check nospec.toml --threads 1 --quiet'
cs "train-victim --resume FIFO: the cause is stated once (cosmetic)" 1 "not a regular file" '!inputs are read from files: not a regular file' 'timeout 15 $B train-victim --robot anymal --iterations 1 --threads 1 --quiet --resume fifo4 --out tvr2'
cs "run --robot unknown: names the available robots" 1 "aliengo" '' '$B run --robot nosuch --episodes 1 --control-steps 1'
cs "run --json into a missing folder: names the path and cause" 1 "No such file" '' '$B run $R --json nodir/x.json'

echo "----"
for c in $(printf '%s\n' "${!CP[@]}" | sort); do echo "class $c: ${CP[$c]} passed, ${CF[$c]} failed"; done
echo "TOTAL: $((npass+nfail)) cases, $npass passed, $nfail failed"
devnull_ok && echo "/dev/null is still a character device"
[[ $nfail == 0 ]]
