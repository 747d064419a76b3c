#include "fuzz/h5_tree.h"

#include <filesystem>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <type_traits>

namespace nlcs::fuzz {
namespace {

// Bounds that keep one input's file small and quick: elements per written
// dataset, frames appended to an extendible one, string bytes.
constexpr std::uint64_t kMaxElements = 1 << 16;
constexpr std::uint64_t kMaxFrames = 16;
constexpr std::uint64_t kFixedWidth = 32;

std::string Parent(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == 0 ? "/" : path.substr(0, slash);
}
std::string Leaf(const std::string& path) { return path.substr(path.rfind('/') + 1); }
std::string Join(const std::string& parent, const std::string& name) {
  return parent == "/" ? "/" + name : parent + "/" + name;
}
bool Under(const std::string& path, const std::string& ancestor) {
  return path == ancestor || (ancestor == "/" ? true : path.rfind(ancestor + "/", 0) == 0);
}

double SomeDouble(Bytes& b) {
  static const double kValues[] = {0.0,
                                   -0.0,
                                   1.0,
                                   -1.0,
                                   0.5,
                                   2.0,
                                   3.0,
                                   4.0,
                                   8.0,
                                   16.0,
                                   100.0,
                                   1e-6,
                                   65535.0,
                                   65536.0,
                                   1e-300,
                                   5e-324,
                                   1e300,
                                   -1e300,
                                   DBL_MAX,
                                   std::numeric_limits<double>::quiet_NaN(),
                                   std::numeric_limits<double>::infinity(),
                                   -std::numeric_limits<double>::infinity(),
                                   2147483647.0,
                                   2147483648.0,
                                   -2147483649.0,
                                   4294967296.0,
                                   9.3e18,
                                   1.9e19,
                                   -9.3e18};
  constexpr unsigned kCount = sizeof kValues / sizeof kValues[0];
  const unsigned pick = b.U8();
  if (pick < kCount) return kValues[pick];
  if (pick < 192) return static_cast<double>(static_cast<int>(pick) - 160);  // -32 .. 31
  const std::uint64_t raw = b.U64();
  double v;
  std::memcpy(&v, &raw, sizeof v);
  return v;
}

std::int64_t SomeInt(Bytes& b) {
  static const std::int64_t kValues[] = {0,
                                         1,
                                         -1,
                                         2,
                                         3,
                                         4,
                                         7,
                                         8,
                                         16,
                                         64,
                                         1000,
                                         1000000000,
                                         INT32_MAX,
                                         std::int64_t{INT32_MAX} + 1,
                                         INT32_MIN,
                                         std::int64_t{INT32_MIN} - 1,
                                         std::int64_t{1} << 32,
                                         (std::int64_t{1} << 32) + 1,
                                         std::int64_t{1} << 40,
                                         INT64_MAX,
                                         INT64_MIN};
  constexpr unsigned kCount = sizeof kValues / sizeof kValues[0];
  const unsigned pick = b.U8();
  if (pick < kCount) return kValues[pick];
  if (pick < 192) return static_cast<std::int64_t>(pick) - 40;  // -19 .. 151
  return static_cast<std::int64_t>(b.U64());
}

// A name for a node or an attribute: HDF5 takes any text but '/' separates.
std::string SomeName(Bytes& b, const std::vector<std::string>& vocabulary) {
  std::string s;
  const unsigned pick = b.U8();
  if (pick < 200 && !vocabulary.empty())
    s = vocabulary[pick % vocabulary.size()];
  else
    s = b.Text(b.U8() % 24);
  std::replace(s.begin(), s.end(), '/', '_');
  return s;
}

std::string SomeString(Bytes& b, const std::vector<std::string>& vocabulary) {
  const unsigned pick = b.U8();
  if (pick < 160 && !vocabulary.empty()) return vocabulary[pick % vocabulary.size()];
  if (pick < 176) return "";
  return b.Text(b.U8() % 48);
}

std::uint64_t SomeDim(Bytes& b, std::uint64_t old) {
  switch (b.U8() % 8) {
    case 0:
      return old;
    case 1:
      return old + 1;
    case 2:
      return old == 0 ? 0 : old - 1;
    case 3:
      return 0;
    case 4:
      return 1;
    case 5:
      return b.U8() % 12;
    case 6:
      return std::uint64_t{1} << (b.U8() % 16);  // huge frames cost nothing when there are none
    default:
      return old * 2;
  }
}

Attr& PickAttr(Node& n, Bytes& b, const std::vector<std::string>& names) {
  if (!n.attrs.empty() && b.U8() < 200) return n.attrs[b.U8() % n.attrs.size()];
  Attr a;
  a.name = SomeName(b, names);
  n.attrs.push_back(a);
  return n.attrs.back();
}

template <typename T>
T Convert(double v) {
  if constexpr (std::is_floating_point_v<T>) {
    return static_cast<T>(v);  // to float: rounds, and overflows to an infinity (IEEE)
  } else {
    if (std::isnan(v)) return 0;
    const double lo = static_cast<double>(std::numeric_limits<T>::min());
    const double hi = static_cast<double>(std::numeric_limits<T>::max());
    if (v <= lo) return std::numeric_limits<T>::min();
    if (v >= hi) return std::numeric_limits<T>::max();
    return static_cast<T>(v);
  }
}

template <typename T>
std::vector<T> Values(const Node& n, std::uint64_t count) {
  std::vector<T> out(count);
  for (std::uint64_t k = 0; k < count; ++k) {
    out[k] = n.values.empty() ? T{} : Convert<T>(n.values[k % n.values.size()]);
  }
  return out;
}

std::uint64_t Count(const h5::Dims& shape, size_t from = 0) {
  std::uint64_t n = 1;
  for (size_t i = from; i < shape.size(); ++i) {
    if (shape[i] != 0 && n > std::numeric_limits<std::uint64_t>::max() / shape[i])
      return UINT64_MAX;
    n *= shape[i];
  }
  return n;
}

template <typename T>
h5::Dataset WriteFrames(const h5::Group& g, const std::string& name, const Node& n) {
  const h5::Dims frame(n.shape.begin() + 1, n.shape.end());
  h5::Dataset d = g.CreateFrames<T>(name, frame);
  const std::uint64_t per_frame = Count(n.shape, 1);
  if (n.shape[0] > 0) {
    if (per_frame > kMaxElements || n.shape[0] > kMaxFrames)
      throw IoError("frames too large to write");
    std::vector<T> values = Values<T>(n, per_frame * n.shape[0]);
    for (std::uint64_t k = 0; k < n.shape[0]; ++k) d.Append(values.data() + k * per_frame);
  }
  return d;
}

void WriteAttrs(const h5::Object& o, const std::vector<Attr>& attrs) {
  for (const Attr& a : attrs) {
    switch (a.kind) {
      case AttrKind::kString:
        o.SetAttribute(a.name, a.strings.empty() ? "" : a.strings[0]);
        break;
      case AttrKind::kDouble:
        o.SetAttribute(a.name, a.numbers.empty() ? 0.0 : a.numbers[0]);
        break;
      case AttrKind::kInt:
        o.SetAttribute(a.name, a.ints.empty() ? std::int64_t{0} : a.ints[0]);
        break;
      case AttrKind::kDoubles:
        o.SetAttribute(a.name, a.numbers);
        break;
      case AttrKind::kInts:
        o.SetAttribute(a.name, a.ints);
        break;
      case AttrKind::kStrings:
        o.SetAttribute(a.name, a.strings);
        break;
    }
  }
}

}  // namespace

// ------------------------------------------------------------------- Node

Node& Node::Str(const std::string& name, const std::string& v) {
  attrs.push_back({name, AttrKind::kString, {}, {}, {v}});
  return *this;
}
Node& Node::Dbl(const std::string& name, double v) {
  attrs.push_back({name, AttrKind::kDouble, {v}, {}, {}});
  return *this;
}
Node& Node::Int(const std::string& name, std::int64_t v) {
  attrs.push_back({name, AttrKind::kInt, {}, {v}, {}});
  return *this;
}
Node& Node::Dbls(const std::string& name, const std::vector<double>& v) {
  attrs.push_back({name, AttrKind::kDoubles, v, {}, {}});
  return *this;
}
Node& Node::Ints(const std::string& name, const std::vector<std::int64_t>& v) {
  attrs.push_back({name, AttrKind::kInts, {}, v, {}});
  return *this;
}
Node& Node::Strs(const std::string& name, const std::vector<std::string>& v) {
  attrs.push_back({name, AttrKind::kStrings, {}, {}, v});
  return *this;
}
Node& Node::Sampling(const std::string& units, double pitch, const std::string& plane) {
  return Str("units", units).Dbl("pitch_m", pitch).Str("plane", plane);
}

// ------------------------------------------------------------------- Tree

Node& Tree::Group(const std::string& path, const std::string& nx_class) {
  nodes_.push_back(NewNode(path));
  if (!nx_class.empty()) nodes_.back().Str("NX_class", nx_class);
  return nodes_.back();
}

Node& Tree::Data(const std::string& path, DataKind kind, h5::Dims shape,
                 std::vector<double> values) {
  Node n = NewNode(path);
  n.group = false;
  n.kind = kind;
  n.shape = std::move(shape);
  n.values = std::move(values);
  nodes_.push_back(std::move(n));
  return nodes_.back();
}

Node& Tree::Text(const std::string& path, const std::string& text) {
  Node& n = Data(path, DataKind::kString, {});
  n.strings = {text};
  return n;
}

Node& Tree::FixedStrings(const std::string& path, std::vector<std::string> entries) {
  Node& n = Data(path, DataKind::kFixedStrings, {entries.size()});
  n.strings = std::move(entries);
  return n;
}

Node* Tree::Find(const std::string& path) {
  for (Node& n : nodes_) {
    if (n.path == path) return &n;
  }
  return nullptr;
}

void Tree::Mutate(Bytes& b) {
  // The file's own vocabulary: node and attribute names, string values.
  std::set<std::string> words = {"phase",     "intensity", "nlcs.run", "nlcs.pokes",
                                 "nlcs.imat", "m",         "1",        "rad",
                                 "ADU",       ".",         "..",       "entry"};
  for (const Node& n : nodes_) {
    if (n.path != "/") words.insert(Leaf(n.path));
    for (const Attr& a : n.attrs) {
      words.insert(a.name);
      for (const std::string& s : a.strings) words.insert(s);
    }
  }
  const std::vector<std::string> vocabulary(words.begin(), words.end());

  for (int edit = 0; edit < 16 && !b.empty(); ++edit) {
    const unsigned op = b.U8() % 12;
    const size_t index = b.U8() % nodes_.size();
    Node& n = nodes_[index];
    switch (op) {
      case 0: {  // drop the node and everything under it
        if (n.path == "/") {
          n.attrs.clear();
          break;
        }
        const std::string gone = n.path;
        nodes_.erase(std::remove_if(nodes_.begin(), nodes_.end(),
                                    [&](const Node& m) { return Under(m.path, gone); }),
                     nodes_.end());
        break;
      }
      case 1:  // drop an attribute
        if (!n.attrs.empty()) n.attrs.erase(n.attrs.begin() + b.U8() % n.attrs.size());
        break;
      case 2: {  // a number
        Attr& a = PickAttr(n, b, vocabulary);
        a.numbers.clear();
        a.ints.clear();
        a.strings.clear();
        if (b.U8() & 1) {
          a.kind = AttrKind::kDouble;
          a.numbers = {SomeDouble(b)};
        } else {
          a.kind = AttrKind::kInt;
          a.ints = {SomeInt(b)};
        }
        break;
      }
      case 3: {  // a string
        Attr& a = PickAttr(n, b, vocabulary);
        a.kind = AttrKind::kString;
        a.numbers.clear();
        a.ints.clear();
        a.strings = {SomeString(b, vocabulary)};
        break;
      }
      case 4: {  // an array
        Attr& a = PickAttr(n, b, vocabulary);
        const unsigned length = b.U8() % 7;
        a.numbers.clear();
        a.ints.clear();
        a.strings.clear();
        switch (b.U8() % 3) {
          case 0:
            a.kind = AttrKind::kDoubles;
            for (unsigned k = 0; k < length; ++k) a.numbers.push_back(SomeDouble(b));
            break;
          case 1:
            a.kind = AttrKind::kInts;
            for (unsigned k = 0; k < length; ++k) a.ints.push_back(SomeInt(b));
            break;
          default:
            a.kind = AttrKind::kStrings;
            for (unsigned k = 0; k < length; ++k) a.strings.push_back(SomeString(b, vocabulary));
        }
        break;
      }
      case 5: {  // another element type or storage (a childless group becomes a dataset)
        if (n.path == "/") break;
        if (n.group) {
          const bool has_children = std::any_of(nodes_.begin(), nodes_.end(), [&](const Node& m) {
            return m.path != n.path && Under(m.path, n.path);
          });
          if (has_children) break;
          n.group = false;
          n.shape = {1};
        }
        n.kind = static_cast<DataKind>(b.U8() % 9);
        if (n.kind == DataKind::kString && n.strings.empty())
          n.strings = {SomeString(b, vocabulary)};
        if (n.shape.empty()) n.shape = {1};
        break;
      }
      case 6: {  // another shape
        if (n.group) break;
        const unsigned rank = b.U8() % 5;
        h5::Dims shape(rank == 0 ? n.shape.size() : rank);
        if (shape.empty()) shape.resize(1);
        for (size_t i = 0; i < shape.size(); ++i)
          shape[i] = SomeDim(b, i < n.shape.size() ? n.shape[i] : 1);
        n.shape = shape;
        break;
      }
      case 7: {  // one element
        if (n.group) break;
        const std::uint64_t count = std::min(Count(n.shape), kMaxElements);
        if (count == 0) break;
        std::vector<double> full(count);
        for (std::uint64_t k = 0; k < count; ++k)
          full[k] = n.values.empty() ? 0.0 : n.values[k % n.values.size()];
        full[b.U16() % count] = SomeDouble(b);
        n.values = std::move(full);
        if (n.kind == DataKind::kFixedStrings && !n.strings.empty()) {
          n.strings[b.U8() % n.strings.size()] = SomeString(b, vocabulary);
        }
        break;
      }
      case 8:  // every element
        if (n.group) break;
        n.values = {SomeDouble(b)};
        if (n.kind == DataKind::kString) n.strings = {SomeString(b, vocabulary)};
        break;
      case 9: {  // another node's attribute, copied here
        const Node& from = nodes_[b.U8() % nodes_.size()];
        if (from.attrs.empty()) break;
        const Attr a = from.attrs[b.U8() % from.attrs.size()];
        Node& to = nodes_[index];
        to.attrs.erase(std::remove_if(to.attrs.begin(), to.attrs.end(),
                                      [&](const Attr& x) { return x.name == a.name; }),
                       to.attrs.end());
        to.attrs.push_back(a);
        break;
      }
      case 10: {  // renamed (with everything under it)
        if (n.path == "/") break;
        const std::string old_path = n.path;
        const std::string new_path = Join(Parent(old_path), SomeName(b, vocabulary));
        for (Node& m : nodes_) {
          if (Under(m.path, old_path)) m.path = new_path + m.path.substr(old_path.size());
        }
        break;
      }
      case 11: {  // copied under another name beside it
        if (n.path == "/") break;
        const std::string old_path = n.path;
        const std::string new_path = Join(Parent(old_path), SomeName(b, vocabulary));
        std::vector<Node> copies;
        for (const Node& m : nodes_) {
          if (!Under(m.path, old_path)) continue;
          Node c = m;
          c.path = new_path + m.path.substr(old_path.size());
          copies.push_back(std::move(c));
        }
        nodes_.insert(nodes_.end(), copies.begin(), copies.end());
        break;
      }
    }
  }
}

bool Tree::Write(const std::string& path) const {
  try {
    const h5::File file = h5::File::Create(path);
    std::map<std::string, h5::Group> groups;
    groups.emplace("/", file);
    std::set<std::string> written = {"/"};
    WriteAttrs(file, nodes_.front().attrs);
    for (size_t i = 1; i < nodes_.size(); ++i) {
      const Node& n = nodes_[i];
      auto parent = groups.find(Parent(n.path));
      const std::string name = Leaf(n.path);
      if (parent == groups.end() || name.empty() || !written.insert(n.path).second) continue;
      const h5::Group& g = parent->second;
      if (n.group) {
        const h5::Group child = g.CreateGroup(name);
        WriteAttrs(child, n.attrs);
        groups.emplace(n.path, child);
        continue;
      }
      const std::uint64_t count = Count(n.shape);
      const bool frames = n.kind == DataKind::kFrames16 || n.kind == DataKind::kFrames32 ||
                          n.kind == DataKind::kFrames64;
      if (!frames && n.kind != DataKind::kString && count > kMaxElements) return false;
      if (frames && n.shape.empty()) return false;
      std::optional<h5::Dataset> d;
      switch (n.kind) {
        case DataKind::kUint16:
          d = g.Write(name, Values<std::uint16_t>(n, count).data(), n.shape, false);
          break;
        case DataKind::kInt64:
          d = g.Write(name, Values<std::int64_t>(n, count).data(), n.shape, false);
          break;
        case DataKind::kFloat32:
          d = g.Write(name, Values<float>(n, count).data(), n.shape, false);
          break;
        case DataKind::kFloat64:
          d = g.Write(name, Values<double>(n, count).data(), n.shape, false);
          break;
        case DataKind::kString:
          d = g.WriteString(name, n.strings.empty() ? "" : n.strings[0]);
          break;
        case DataKind::kFixedStrings: {
          const std::uint64_t entries = n.shape.empty() ? 0 : n.shape[0];
          d = g.CreateFixedStrings(name, entries, kFixedWidth);
          for (std::uint64_t k = 0; k < entries && !n.strings.empty(); ++k) {
            d->WriteStringAt(k, n.strings[k % n.strings.size()]);
          }
          break;
        }
        case DataKind::kFrames16:
          d = WriteFrames<std::uint16_t>(g, name, n);
          break;
        case DataKind::kFrames32:
          d = WriteFrames<float>(g, name, n);
          break;
        case DataKind::kFrames64:
          d = WriteFrames<double>(g, name, n);
          break;
      }
      WriteAttrs(*d, n.attrs);
    }
    return true;
  } catch (const IoError&) {
    return false;
  }
}

int InitializeStructuredTarget(Tree (*baseline)(), const std::string& path, void (*read)(const std::string&),
                               const std::string& reader) {
  if (!baseline().Write(path)) Finding("the baseline file for " + reader + " cannot be written");
  try {
    read(path);
  } catch (const InputError& e) {
    Finding(reader + " refuses the baseline (update fuzz/h5_baselines.cc): " + e.what());
  }
  return 0;
}

int RunStructuredInput(const std::uint8_t* data, std::size_t size, Tree (*baseline)(), const std::string& path,
                       void (*read)(const std::string&)) {
  Tree tree = baseline();
  Bytes bytes(data, size);
  tree.Mutate(bytes);
  std::filesystem::remove(path);
  if (!tree.Write(path)) return -1;  // HDF5 cannot hold it: tests nothing, kept out of the corpus
  Guard([&] { read(path); });
  return 0;
}

}  // namespace nlcs::fuzz
