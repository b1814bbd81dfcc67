#!/usr/bin/env bash
# The distributed engine's checks under MPI, on 2, 3 and 4 ranks (oversubscribed where
# the machine has fewer cores), each under a time limit so that a hang is a failure:
# agreement with the serial run in 2D and 3D (also with shifting, the mixed source, SPS,
# the consistent scheme and a new cut of the domain at every rebuild), of periodic channels with a moving wall
# (and with mirror walls), repeatability, the command's output, the jet (its files, a
# resume), exit status 2 on every rank when one finds bad input, the probes and the
# energy budget against the serial run's files (straight and resumed), the health checks
# on all ranks, SIGTERM to one rank, a rank killed and its run resumed on other rank
# counts from its last checkpoint, and the abort of every rank when one fails.  Run from
# the repository root.
set -euo pipefail
MPIEXEC=(mpiexec --oversubscribe)
if [ "$(id -u)" = 0 ]; then MPIEXEC+=(--allow-run-as-root); fi
LIMIT=${MPI_TEST_LIMIT:-900}
for n in 2 4; do
    timeout "$LIMIT" "${MPIEXEC[@]}" -n "$n" python tests/mpi/dam_break_agreement.py
    timeout "$LIMIT" "${MPIEXEC[@]}" -n "$n" python tests/mpi/dam_break_agreement.py \
        --case dam-break-3d
done
# what is off by default: shifting, the mixed source, the SPS closure
timeout "$LIMIT" "${MPIEXEC[@]}" -n 4 python tests/mpi/dam_break_agreement.py \
    --set scheme.shifting.kind=lind --set scheme.source.kind=mixed
timeout "$LIMIT" "${MPIEXEC[@]}" -n 4 python tests/mpi/dam_break_agreement.py \
    --set turbulence=sps --set scheme.gradient.kind=stabilized
# the parts that read values of their own at neighbours within one call (their halo
# hook): the consistent scheme with the dynamic stabilization, the velocity filter and
# the extrapolated surface (whose values its defect reads), its first passes to their own
# tolerance (tight here: a looser one leaves them as far apart as the ranks' multigrid
# iterates, which the comparison with the serial run does not allow); the extrapolated
# surface
timeout "$LIMIT" "${MPIEXEC[@]}" -n 4 python tests/mpi/dam_break_agreement.py \
    --set scheme.gradient.kind=stabilized --set scheme.source.kind=mixed \
    --set scheme.laplacian.correction=gradient-divergence \
    --set scheme.laplacian.correction_passes=3 --set scheme.collision.kind=dynamic \
    --set scheme.collision.distance=0.95 --set scheme.filter.kind=bilaplacian \
    --set scheme.free_surface.pressure=extrapolated \
    --set scheme.laplacian.correction_tolerance=1e-9
timeout "$LIMIT" "${MPIEXEC[@]}" -n 4 python tests/mpi/dam_break_agreement.py \
    --set scheme.gradient.kind=stabilized --set scheme.source.kind=mixed \
    --set scheme.free_surface.pressure=extrapolated
# the dynamic stabilization after the correction (its pairs read the halo's velocities)
timeout "$LIMIT" "${MPIEXEC[@]}" -n 4 python tests/mpi/dam_break_agreement.py \
    --set scheme.collision.kind=dynamic --set scheme.collision.distance=0.9 \
    --set scheme.shifting.kind=lind
# a new cut of the domain at every rebuild (particles from any rank to any rank)
timeout "$LIMIT" "${MPIEXEC[@]}" -n 4 python tests/mpi/dam_break_agreement.py --rebalance 1
# periodic channels, one with a moving wall, on an odd number of ranks
timeout "$LIMIT" "${MPIEXEC[@]}" -n 3 python tests/mpi/channel_agreement.py
timeout "$LIMIT" "${MPIEXEC[@]}" -n 3 python tests/mpi/channel_agreement.py \
    --set scheme.walls.kind=mirror
timeout "$LIMIT" "${MPIEXEC[@]}" -n 2 python tests/mpi/cli_run.py
# the jet: its kinematic zone's state carried with the particles, its recorder's files,
# a stop and a resume
timeout "$LIMIT" "${MPIEXEC[@]}" -n 2 python tests/mpi/jet_agreement.py
# probes and the energy budget against the serial run's files, straight and resumed
timeout "$LIMIT" "${MPIEXEC[@]}" -n 2 python tests/mpi/probes.py
timeout "$LIMIT" "${MPIEXEC[@]}" -n 3 python tests/mpi/probes.py --case dam-break-lobovsky
timeout 300 "${MPIEXEC[@]}" -n 2 python tests/mpi/bad_input.py
# the health checks on all ranks: a warning as in the serial run, a stop (exit 3) on all
timeout 300 "${MPIEXEC[@]}" -n 2 python tests/mpi/health.py
# SIGTERM to one rank: all stop after the same step with its checkpoint, which resumes
timeout 300 "${MPIEXEC[@]}" -n 2 python tests/mpi/interrupt.py
# a rank killed in step 13 of a 4-rank run: mpiexec ends at once (not by the time
# limit), and the checkpoint of step 8 resumes on 2 ranks and on one
ckpt=$(mktemp -d)
set +e
start=$SECONDS
timeout 120 "${MPIEXEC[@]}" -n 4 python tests/mpi/kill.py "$ckpt/run" >"$ckpt/log" 2>&1
status=$?
set -e
if [ "$status" = 0 ] || [ "$status" = 124 ] || ! grep -q "rank 1 .*exited on signal 9" "$ckpt/log"
then
    cat "$ckpt/log"
    echo "tests/mpi: a killed rank did not stop all ranks (exit status $status)" >&2
    exit 1
fi
echo "tests/mpi: a killed rank stopped all ranks (exit status $status, $((SECONDS - start)) s)"
timeout 300 "${MPIEXEC[@]}" -n 2 python tests/mpi/resume.py "$ckpt/run"
rm -rf "$ckpt"
log=$(mktemp)
set +e
timeout 300 "${MPIEXEC[@]}" -n 2 python tests/mpi/abort.py >"$log" 2>&1
status=$?
set -e
if [ "$status" = 0 ] || [ "$status" = 124 ] || ! grep -q "mpsflow: rank 1: RuntimeError" "$log"; then
    cat "$log"
    echo "tests/mpi: a failing rank did not stop all ranks (exit status $status)" >&2
    exit 1
fi
rm -f "$log"
echo "tests/mpi: a failing rank stopped all ranks (exit status $status)"
