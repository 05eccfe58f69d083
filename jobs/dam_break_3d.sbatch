#!/bin/bash
# jobs/dam_break_3d.sbatch -- the full 3D dam break onto the elastic plate (issue #6):
# cases/dam_break_elastic_plate_3d.yaml at dp = 0.001 m (the original study's resolution:
# 16 M water, ~22 M particles in all, 1 s of flow), one MPI rank per GPU.
#
#   sbatch jobs/dam_break_3d.sbatch                                  # 2 nodes x 4 GPUs
#   jobs/chain.sh -n 4 jobs/dam_break_3d.sbatch                      # 4 chained 24 h jobs
#   PARSPH_TEMPLATE=cpu.sbatch sbatch jobs/dam_break_3d.sbatch --nodes=8 --ntasks-per-node=16 \
#       --cpus-per-task=4 --gpus-per-task=0                          # the same on CPU nodes
#
# This is a thin wrapper: it sets the 3D case, an output folder and the resolution, then runs
# jobs/gpu.sbatch (or PARSPH_TEMPLATE, e.g. cpu.sbatch) in this shell, so the guard, restarts,
# --max-wall and exit codes are exactly those of the templates (see jobs/README.md). The #SBATCH
# lines below are the ones Slurm reads (the template's are plain comments when sourced).
#
# Environment (besides everything gpu.sbatch / cpu.sbatch read):
#   CASE              default cases/dam_break_elastic_plate_3d.yaml
#   OUT               default out/dam_break_elastic_plate_3d_dp<DP>
#   PARSPH_DP         particle spacing, default 0.001 (the full tier); 0.002 is the case file's
#   PARSPH_TEMPLATE   gpu.sbatch (default) or cpu.sbatch
# Arguments are appended to the parsph command line after --set particles.dp=<DP>, so a later
# --set of the same key wins.
#
# Sizing (benchmarks/README.md, "3D"): the memory count of benchmarks/cpu_3d.py puts the full case
# at ~2.3 kB per particle, i.e. ~52 GB: one 80 GB GPU holds it, 8 ranks leave room for ghosts and
# for the thin-plate data. Slabs along x (0.8 m): at most 0.8 / (2.2 h) = 181 ranks; the
# communication model there recommends <= 8-16 slab ranks for this case. The CUDA backend
# (--backend cuda, added by gpu.sbatch) runs one rank per GPU, the gate's motion and removal on
# the device; it has been checked under numba-cuda's simulator only (equal to the CPU to the last
# bit on 1 and 2 ranks), not yet on a GPU: run a short job first (--set time.end=0.01). At
# dp = 0.001 the plate is 4 particles thick, so the thin-plate treatment is off; at coarser dp it
# is on, on the GPU as on the CPU.
#
#SBATCH --job-name=parsph-db3d
#SBATCH --nodes=2
#SBATCH --ntasks-per-node=4
#SBATCH --gpus-per-task=1
#SBATCH --cpus-per-task=8
#SBATCH --time=24:00:00
#SBATCH --output=%x-%j.out
# PLACEHOLDERS, site specific -- remove the extra '#' to enable:
##SBATCH --partition=gpu
##SBATCH --account=myproject
##SBATCH --mem-per-cpu=4G
#
# USR1 to the job steps (the srun'd parsph ranks), not B: (the batch shell): see gpu.sbatch.
#SBATCH --signal=USR1@300

set -uo pipefail

PARSPH_DP="${PARSPH_DP:-0.001}"
export CASE="${CASE:-cases/dam_break_elastic_plate_3d.yaml}"
export OUT="${OUT:-out/dam_break_elastic_plate_3d_dp${PARSPH_DP}}"

# the same search as the templates (Slurm runs a copy of this script from its spool dir)
_find_jobs_dir() {
    local d
    for d in "${PARSPH_JOBS_DIR:-}" "$(dirname "$0")" "${SLURM_SUBMIT_DIR:-.}/jobs" "${SLURM_SUBMIT_DIR:-.}"; do
        if [[ -n "$d" && -f "$d/env.sh" && -f "$d/should_continue.sh" ]]; then
            (cd "$d" && pwd)
            return 0
        fi
    done
    return 1
}
JOBS_DIR="$(_find_jobs_dir)" || {
    echo "[parsph-job] ERROR: cannot find jobs/env.sh; set PARSPH_JOBS_DIR" >&2
    exit 1
}
export PARSPH_JOBS_DIR="$JOBS_DIR"
template="${PARSPH_TEMPLATE:-gpu.sbatch}"
if [[ ! -f "$JOBS_DIR/$template" ]]; then
    echo "[parsph-job] ERROR: no template $JOBS_DIR/$template (PARSPH_TEMPLATE)" >&2
    exit 1
fi

set -- --set "particles.dp=${PARSPH_DP}" "$@"
# shellcheck source=gpu.sbatch
source "$JOBS_DIR/$template"
