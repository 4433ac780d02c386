# Environment of the imp_ros commands. Source it (the ./imp entry script does):
#     source tools/env.sh
# Uses only the repo's .venv: no system ROS install is consulted.
_imp_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# ament_index_python finds packages (imp_ros, imp_msgs, the ROS wheels) here.
export AMENT_PREFIX_PATH="$_imp_root/.venv"
case ":${PATH}:" in
  ":$_imp_root/.venv/bin:"*) ;;
  *) export PATH="$_imp_root/.venv/bin:${PATH}" ;;
esac
export VIRTUAL_ENV="$_imp_root/.venv"
# rcl writes a log file per process: keep them out of ~/.ros/log.
if [[ -z "${ROS_LOG_DIR:-}" ]]; then
  export ROS_LOG_DIR="${TMPDIR:-/tmp}/imp_ros-ros-log-$(id -u)"
fi
mkdir -p "$ROS_LOG_DIR"
# Fast DDS is the only RMW published as wheels.
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
# Its profile for imp_ros (config/fastdds.xml: reliable writers' heartbeat period).
export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE-$_imp_root/config/fastdds.xml}"
# Discovery stays on this machine unless the caller asks otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
# The same floating point on every x86-64 machine: numpy's kernels of its baseline (x86-64-v2) and
# OpenBLAS's Nehalem ones, not those the CPU would pick (AVX2, AVX-512). The closed loop is chaotic
# in the last bits: with the CPU's own kernels, random layouts 5 and 9 and a probing estimate passed
# on one machine and failed on another, same code and wheels (docs/BENCHMARKS.md, session 12).
# Set either variable beforehand to choose otherwise.
export NPY_DISABLE_CPU_FEATURES="${NPY_DISABLE_CPU_FEATURES-X86_V3 X86_V4}"
export OPENBLAS_CORETYPE="${OPENBLAS_CORETYPE-Nehalem}"
# One OpenBLAS thread a process: the graph's nodes and the campaign's workers are processes of their
# own on a few cores, and the matrices are small (6 × 6): OpenBLAS's thread pool only costs there
# (np.linalg.solve of 6 × 6 took 45 µs with it, 21 µs without, on a 2-core machine).
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS-1}"
unset _imp_root
