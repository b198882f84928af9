#!/usr/bin/env bash
# The out-of-tree plugin build of docs/writing-plugins.md, for real: installs this build into a
# temporary prefix, builds docs/examples/plugin against it with find_package(Spillway), and has the
# installed program load the plugin, list its nodes and format, and write its value type.
#   plugin_package.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build=$1
source=$2
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "plugin_package: $*" >&2; exit 1; }

cmake --install "$build" --prefix "$work/prefix" > "$work/install.log" || { cat "$work/install.log"; fail "install failed"; }
[[ -f "$work/prefix/lib/cmake/Spillway/SpillwayConfig.cmake" ]] || fail "no SpillwayConfig.cmake installed"
[[ -f "$work/prefix/include/spillway/mesh.hpp" && -f "$work/prefix/include/spillway/database/group_db.hpp" ]] ||
  fail "the core and family headers are not installed"

generator=()
command -v ninja > /dev/null && generator=(-G Ninja)
cmake -S "$source/docs/examples/plugin" -B "$work/plugin" "${generator[@]}" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$work/prefix" > "$work/configure.log" 2>&1 || { cat "$work/configure.log"; fail "configure failed"; }
cmake --build "$work/plugin" > "$work/build.log" 2>&1 || { cat "$work/build.log"; fail "build failed"; }

spillway=("$work/prefix/bin/spillway" --plugin "$work/plugin/libhello_plugin.so")
nodes=$("${spillway[@]}" nodes example.Wave example.MeshSummary) || fail "the installed program did not load the plugin"
grep -q "example.MeshSummary" <<< "$nodes" || fail "example.MeshSummary is not listed: $nodes"
grep -q "in   mesh: mesh" <<< "$nodes" || fail "example.MeshSummary does not take a mesh: $nodes"
formats=$("${spillway[@]}" formats) || fail "formats failed"
grep -q "^meshinfo  (.meshinfo)  holds mesh_summary" <<< "$formats" || fail "the plugin's format is not listed: $formats"
grep -q "^vdb " <<< "$formats" || fail "the surface family's format is not listed: $formats"

# A graph that uses the plugin's node on a built-in family's output: the Wave's table goes to CSV and
# the installed program runs it (the mesh path is tested in-process by test_plugin_example).
mkdir -p "$work/run"
cat > "$work/run/g.yaml" << 'YAML'
spillway: 1
frames: 0:1
nodes:
  wave: {type: example.Wave, params: {frequency: 1, amplitude: 0.5}}
  write: {type: Writer, inputs: {value: wave.wave}, params: {path: "out/wave.{frame:04d}.csv"}}
outputs: [write]
YAML
(cd "$work/run" && "${spillway[@]}" run g.yaml --quiet) || fail "the graph did not run"
[[ -f "$work/run/out/wave.0001.csv" ]] || fail "no output written"
echo "plugin_package: built against the installed package, loaded, listed and run"
