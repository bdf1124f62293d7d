#!/bin/bash
# The copper Taylor bar of Johnson & Cook (1983) at 190 m/s with one material in three codes:
# isothermal, rate-independent, Johnson-Cook hardening times a fixed rate factor 1.25.
# The CalculiX decks come from peers/calculix/gen.py (--bar copper), read by its post.py.
# Needs: ccx (Debian calculix-ccx 2.20), lmp with MACHDYN (PyPI lammps), slrkpm on PATH.
# Writes runs/ beside this file; about 35 minutes on two cores, one job at a time.
set -e
cd "$(dirname "$0")"; top=$(pwd)
export OMP_NUM_THREADS=1
mkdir -p runs
for m in "6 40" "8 53" "10 67"; do
  set -- $m; j=q$(printf %02d $1)
  mkdir -p runs/$j && (cd runs/$j &&
    python3 "$top/../calculix/gen.py" --bar copper --v0 190 --rate-factor 1.25 --model q3d \
      --nr $1 --nz $2 --dtfac 0.25 --outdt 5e-6 --tend 100e-6 \
      --tpoints 20e-6,40e-6,60e-6,80e-6,100e-6 -o $j.inp &&
    ccx -i $j > $j.log && python3 "$top/../calculix/post.py" $j --model q3d --json $j.json > $j.post.txt)
  tail -1 runs/$j/$j.post.txt
done
(cd runs && lmp -in "$top/in.taylor_copper" -var nr 8 -var tend 100e-6 -log iso.log > /dev/null &&
  lmp -in "$top/in.taylor_copper" -var nr 8 -var tend 100e-6 -var JC_A 90e6 -var JC_B 292e6 \
    -var JC_C 0.025 -log jc.log > /dev/null)
grep FINAL runs/iso.log runs/jc.log
slrkpm run cu190_iso_plane.ron --out runs/slrkpm_05 --no-mcap --quiet
slrkpm run cu190_iso_plane.ron --set 'bodies[bar].spacing=0.00033' --out runs/slrkpm_033 --no-mcap --quiet
