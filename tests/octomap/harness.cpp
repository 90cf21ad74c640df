// OctoMap's side of the comparison tests and benchmark (built by tests/tests/octomap.rs and
// the map benchmark against Debian's liboctomap-dev):
//
//   harness insert RES SCANS.bin OUT.bt   insertPointCloud every scan, write OUT.bt, and print
//                                          the occupied voxels (leaf keys, pruned nodes expanded)
//   harness read-bt FILE.bt               read a .bt and print its occupied voxels the same way
//   harness read-ot FILE.ot               the same for a full .ot file
//   harness bench RES SCANS.bin REPEATS   time the insertion; print "seconds bytes"
//
// SCANS.bin: u32 scan count, then per scan f32 origin[3], u32 n, n x f32 point[3] (little endian).
#include <octomap/octomap.h>
#include <octomap/OcTree.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

using namespace octomap;

struct Scan {
  point3d origin;
  Pointcloud points;
};

static std::vector<Scan> read_scans(const char* path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) { std::cerr << "cannot open " << path << "\n"; std::exit(2); }
  uint32_t count = 0;
  in.read(reinterpret_cast<char*>(&count), 4);
  std::vector<Scan> scans(count);
  for (auto& s : scans) {
    float o[3];
    uint32_t n = 0;
    in.read(reinterpret_cast<char*>(o), 12);
    in.read(reinterpret_cast<char*>(&n), 4);
    s.origin = point3d(o[0], o[1], o[2]);
    s.points.reserve(n);
    for (uint32_t i = 0; i < n; ++i) {
      float p[3];
      in.read(reinterpret_cast<char*>(p), 12);
      s.points.push_back(p[0], p[1], p[2]);
    }
  }
  if (!in) { std::cerr << "truncated " << path << "\n"; std::exit(2); }
  return scans;
}

static void print_occupied(OcTree& tree) {
  const double res = tree.getResolution();
  for (auto it = tree.begin_leafs(), end = tree.end_leafs(); it != end; ++it) {
    if (!tree.isNodeOccupied(*it)) continue;
    const double size = it.getSize();
    const point3d c = it.getCoordinate();
    const int n = static_cast<int>(std::lround(size / res));
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k) {
          const point3d p(c.x() - size / 2 + (i + 0.5) * res, c.y() - size / 2 + (j + 0.5) * res,
                          c.z() - size / 2 + (k + 0.5) * res);
          const OcTreeKey key = tree.coordToKey(p);
          std::printf("%u %u %u\n", key[0], key[1], key[2]);
        }
  }
}

int main(int argc, char** argv) {
  if (argc < 3) { std::cerr << "usage: see the comment at the top\n"; return 2; }
  const std::string cmd = argv[1];
  if (cmd == "insert" && argc == 5) {
    OcTree tree(std::stod(argv[2]));
    for (const auto& s : read_scans(argv[3])) tree.insertPointCloud(s.points, s.origin);
    if (!tree.writeBinary(argv[4])) { std::cerr << "cannot write " << argv[4] << "\n"; return 1; }
    print_occupied(tree);
    return 0;
  }
  if (cmd == "read-bt" && argc == 3) {
    OcTree tree(0.1);
    if (!tree.readBinary(argv[2])) { std::cerr << "OctoMap could not read " << argv[2] << "\n"; return 1; }
    print_occupied(tree);
    return 0;
  }
  if (cmd == "read-ot" && argc == 3) {
    std::unique_ptr<AbstractOcTree> any(AbstractOcTree::read(argv[2]));
    OcTree* tree = dynamic_cast<OcTree*>(any.get());
    if (!tree) { std::cerr << "OctoMap could not read " << argv[2] << "\n"; return 1; }
    print_occupied(*tree);
    return 0;
  }
  if (cmd == "bench" && argc == 5) {
    const auto scans = read_scans(argv[3]);
    const int repeats = std::stoi(argv[4]);
    double best = 1e30;
    size_t bytes = 0;
    for (int r = 0; r < repeats; ++r) {
      OcTree tree(std::stod(argv[2]));
      const auto t0 = std::chrono::steady_clock::now();
      for (const auto& s : scans) tree.insertPointCloud(s.points, s.origin);
      const double dt = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      best = std::min(best, dt);
      bytes = tree.memoryUsage();
    }
    std::printf("%.6f %zu\n", best, bytes);
    return 0;
  }
  std::cerr << "unknown command " << cmd << "\n";
  return 2;
}
