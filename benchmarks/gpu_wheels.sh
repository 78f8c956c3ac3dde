#!/bin/bash
# Builds the wheel folders that the GPU stages carry (docs/gpu.md, benchmarks/gpu_session.sh), on
# a machine with PyPI access, from the repository root: bash benchmarks/gpu_wheels.sh
#   .wa  Taichi 1.7.4 and the small pure-Python packages the device image lacks (~60 MB)
#   .wb  Warp 1.20.1 unpacked, xz-compressed, part aa (51 MB)
#   .wc  its part ab and warp.sha256, the archive's checksum
#   .wd  the cuDSS 0.8.0.10 library (CUDA 13 build), xz-compressed, part aa (51 MB)
#   .we  its part ab, cudss.sha256, and the nvmath-python, cuda-core, cuda-pathfinder wheels
# Each folder stays under the 64 MiB a device call carries with the tree.  All five are ignored by
# git (.gitignore).  About 6 minutes on 2 cores, most of it xz.
set -euo pipefail
ROOT=$PWD
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
PLATFORMS="--platform manylinux2014_x86_64 --platform manylinux_2_17_x86_64 --platform manylinux_2_24_x86_64
 --platform manylinux_2_27_x86_64 --platform manylinux_2_28_x86_64 --platform manylinux_2_34_x86_64"
# shellcheck disable=SC2086
get() { python3 -m pip download -q --python-version 3.12 --implementation cp --abi cp312 \
            --only-binary=:all: $PLATFORMS "$@"; }
pack() {   # $1 archive name, $2 folder of part aa, $3 folder of part ab, $4... tar's paths (in $PWD)
    local name=$1 a=$2 b=$3; shift 3
    tar cf - "$@" | xz -T2 -9 > "$WORK/$name.tar.xz"
    (cd "$WORK" && split -b 51000000 "$name.tar.xz" "$name.part." \
        && test ! -e "$name.part.ac" || { echo "$name: more than two parts" >&2; exit 1; })
    mv "$WORK/$name.part.aa" "$ROOT/$a/" && mv "$WORK/$name.part.ab" "$ROOT/$b/"
    (cd "$WORK" && sha256sum "$name.tar.xz" | cut -d' ' -f1) > "$ROOT/$b/$name.sha256"
}
rm -rf .wa .wb .wc .wd .we && mkdir .wa .wb .wc .wd .we

# .wa: Taichi and what the image lacks, with their dependencies, less what the image has
get -d "$WORK/a" taichi==1.7.4 pydantic kneed pytest meshio pyamg dill threadpoolctl
for f in "$WORK"/a/*.whl; do
    case $(basename "$f") in
        numpy-*|scipy-*|rich-*|markdown*|mdurl-*|pygments-*|Pygments-*|colorama-*|packaging-*) ;;
        *) cp "$f" .wa/ ;;
    esac
done

# .wb, .wc: Warp's files as one archive in two parts
get --no-deps -d "$WORK/w" warp-lang==1.20.1
mkdir "$WORK/wu" && (cd "$WORK/wu" && unzip -q "$WORK"/w/warp_lang-*.whl \
    && pack warp .wb .wc warp warp_lang-1.20.1.dist-info)

# .wd, .we: the cuDSS library alone (its multithreading and communication layers are not used)
get --no-deps -d "$WORK/c" nvidia-cudss-cu13==0.8.0.10 nvmath-python==1.0.1 cuda-core==1.3.1 \
    cuda-pathfinder==1.9.1
mkdir "$WORK/cu" && (cd "$WORK/cu" && unzip -q "$WORK"/c/nvidia_cudss_cu13-*.whl \
    && pack cudss .wd .we nvidia/cu13/lib/libcudss.so.0 nvidia_cudss_cu13-0.8.0.10.dist-info)
cp "$WORK"/c/nvmath_python-*.whl "$WORK"/c/cuda_core-*.whl "$WORK"/c/cuda_pathfinder-*.whl .we/

du -sh .wa .wb .wc .wd .we
