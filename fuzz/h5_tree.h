// Structure-aware inputs for the HDF5 readers. Raw bytes handed to libhdf5
// mostly exercise libhdf5's own parser; what nlcs owns is its readers'
// logic. So each HDF5 target starts from a Tree: an in-memory picture of a
// valid nlcs file (groups, datasets, attributes, with their types, shapes
// and values), lets the fuzz bytes edit it (drop or rename a node or an
// attribute, change a type, a shape, a value: NaN, infinities, huge and
// negative sizes, strings from the file's own vocabulary), then writes it
// with the project's own h5 layer (io/h5.h) as a VALID HDF5 file for the
// reader under test.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "fuzz/fuzz_util.h"
#include "io/h5.h"

namespace nlcs::fuzz {

enum class AttrKind { kString, kDouble, kInt, kDoubles, kInts, kStrings };

struct Attr {
  std::string name;
  AttrKind kind = AttrKind::kString;
  std::vector<double> numbers;       // kDouble (one), kDoubles
  std::vector<std::int64_t> ints;    // kInt (one), kInts
  std::vector<std::string> strings;  // kString (one), kStrings
};

// How a dataset is stored. kFrames: extendible along axis 0 (chunk = one
// frame), as run files store frames; shape[0] frames are appended.
enum class DataKind {
  kUint16,
  kInt64,
  kFloat32,
  kFloat64,
  kString,
  kFixedStrings,
  kFrames16,
  kFrames32,
  kFrames64
};

struct Node {
  std::string path;  // "/entry/frames/data"; "/" is the root
  bool group = true;
  DataKind kind = DataKind::kFloat64;
  h5::Dims shape;
  std::vector<double> values;        // numeric datasets: row-major, cycled to fill the shape
  std::vector<std::string> strings;  // kString (one), kFixedStrings (one per entry)
  std::vector<Attr> attrs;

  Node& Str(const std::string& name, const std::string& v);
  Node& Dbl(const std::string& name, double v);
  Node& Int(const std::string& name, std::int64_t v);
  Node& Dbls(const std::string& name, const std::vector<double>& v);
  Node& Ints(const std::string& name, const std::vector<std::int64_t>& v);
  Node& Strs(const std::string& name, const std::vector<std::string>& v);
  // units, pitch_m, plane (the sampling every array carries).
  Node& Sampling(const std::string& units, double pitch, const std::string& plane);
};

class Tree {
 public:
  Tree() { nodes_.push_back(NewNode("/")); }
  Node& Root() { return nodes_.front(); }
  Node& Group(const std::string& path, const std::string& nx_class = "");
  Node& Data(const std::string& path, DataKind kind, h5::Dims shape,
             std::vector<double> values = {});
  Node& Text(const std::string& path, const std::string& text);
  Node& FixedStrings(const std::string& path, std::vector<std::string> entries);
  Node* Find(const std::string& path);

  // Applies up to 16 edits read from `bytes` (none for an empty input).
  void Mutate(Bytes& bytes);
  // Writes the tree as a new HDF5 file. Returns false if the h5 layer
  // refused it (an IoError: HDF5 cannot hold what the edits asked for, e.g.
  // a chunk over 4 GiB), in which case the input tests nothing.
  bool Write(const std::string& path) const;
  std::size_t size() const { return nodes_.size(); }

 private:
  static Node NewNode(std::string path) {
    Node n;
    n.path = std::move(path);
    return n;
  }
  std::vector<Node> nodes_;  // parents before children
};

// The baseline trees: what io/'s writers write for a small, valid file.
Tree RunFileTree();   // nlcs.run: 2 frames, 2 channels, truth
Tree PokeFileTree();  // nlcs.pokes v2: 3 pokes (all complete) of 3 actuators, 2 channels, 1 fault
Tree PokeFileTreeV1();  // the same as schema version 1 wrote it (float32 means)
Tree ImatFileTree();  // nlcs.imat: phase and intensity spaces, 3 actuators, 2 planes

// The two libFuzzer entry points of a structure-aware HDF5 target: `baseline`
// makes the valid file, `read` runs the reader under test on a path
// (`reader` names it in findings). Initialize checks the reader still
// accepts the baseline (else the schema moved: update h5_baselines.cc);
// TestOneInput edits the baseline with the fuzz bytes, writes it to `path`
// and reads it under Guard.
int InitializeStructuredTarget(Tree (*baseline)(), const std::string& path, void (*read)(const std::string&),
                               const std::string& reader);
int RunStructuredInput(const std::uint8_t* data, std::size_t size, Tree (*baseline)(), const std::string& path,
                       void (*read)(const std::string&));

}  // namespace nlcs::fuzz
