// The two per-point stages of the default profile done with PCL, as a C++/PCL implementation would do them:
// the baseline of benches/bench_pcl.py (issue 12), which compiles this file where PCL is installed
// (apt-get install libpcl-dev) and runs it on the same no-ground clouds as rptrack's stages.
//
// 1. Background model (Algorithm 1, the `nearest` matching of rptrack's default profile): the first cloud,
//    voxelised at corr_dist (pcl::VoxelGrid), starts the model with `initial` probability. Every later cloud:
//    each point's nearest model point (pcl::KdTreeFLANN over the model as it stood at the frame's start, built
//    once per frame) or nearest point added in this frame (pcl::octree::OctreePointCloudSearch, to which points
//    are added as they come), whichever is nearer, within corr_dist: used, foreground when its probability is
//    at most the threshold; none: the point is added with fade_in*dt and is foreground. Then Equation 1 and
//    the points at 0 removed.
// 2. Clusters (the `component` rule): the cloud voxelised at `voxel` (pcl::VoxelGrid, its leaf layout kept to
//    mark the voxels that hold a foreground point), pcl::EuclideanClusterExtraction at `radius` over all
//    voxels (pcl::search::KdTree), and a cluster valid when it holds foreground and its foreground share is
//    at least min_fg_share.
//
// Input (argv[1]): "RPTF" u32 frames, then per frame f64 stamp, u32 n, n*3 f32 (x, y, z). Then argv[2..8]:
// corr_dist threshold fade_in fade_out initial voxel radius min_fg_share. Output: one line per frame,
// "frame background_ms clusters_ms n_foreground n_valid_clusters n_model".

#include <pcl/filters/voxel_grid.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/octree/octree_search.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>
#include <pcl/segmentation/extract_clusters.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <vector>

using Cloud = pcl::PointCloud<pcl::PointXYZ>;

struct Params {
  float corr, threshold, fade_in, fade_out, initial, voxel, radius, min_fg_share;
};

static double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

struct Background {
  Cloud::Ptr points{new Cloud};
  std::vector<float> prob;
  double last = 0;
  bool started = false;

  std::vector<char> process(const Cloud::Ptr &cloud, double stamp, const Params &p) {
    std::vector<char> fg(cloud->size(), 0);
    if (!started || stamp < last) {
      pcl::VoxelGrid<pcl::PointXYZ> grid;
      grid.setInputCloud(cloud);
      grid.setLeafSize(p.corr, p.corr, p.corr);
      points.reset(new Cloud);
      grid.filter(*points);
      prob.assign(points->size(), p.initial);
      last = stamp;
      started = true;
      return fg;
    }
    const float dt = static_cast<float>(stamp - last);
    const float r2 = p.corr * p.corr;
    const float new_theta = std::min(p.fade_in * dt, 1.0f);
    const size_t n_old = points->size();
    pcl::KdTreeFLANN<pcl::PointXYZ> tree;
    if (n_old) tree.setInputCloud(points);
    Cloud::Ptr added(new Cloud);
    pcl::octree::OctreePointCloudSearch<pcl::PointXYZ> octree(p.corr);
    octree.setInputCloud(added);
    std::vector<char> used(n_old, 0);
    std::vector<float> added_prob;
    std::vector<int> idx(1);
    std::vector<float> d2(1);
    for (size_t i = 0; i < cloud->size(); ++i) {
      const auto &q = (*cloud)[i];
      long best = -1;
      float best_d2 = r2;
      if (n_old && tree.nearestKSearch(q, 1, idx, d2) == 1 && d2[0] <= r2) {
        best = idx[0];
        best_d2 = d2[0];
      }
      if (!added->empty() && octree.nearestKSearch(q, 1, idx, d2) == 1 && d2[0] <= r2 &&
          (best < 0 || d2[0] < best_d2)) {
        best = static_cast<long>(n_old) + idx[0];
        best_d2 = d2[0];
      }
      if (best >= 0) {
        if (static_cast<size_t>(best) < n_old) {
          used[best] = 1;
          fg[i] = prob[best] <= p.threshold;
        } else {
          used.resize(std::max(used.size(), static_cast<size_t>(best) + 1), 0);
          used[best] = 1;
          fg[i] = added_prob[best - n_old] <= p.threshold;
        }
      } else {
        octree.addPointToCloud(q, added);
        added_prob.push_back(new_theta);
        fg[i] = 1;
      }
    }
    used.resize(n_old + added->size(), 0);
    Cloud::Ptr next(new Cloud);
    std::vector<float> next_prob;
    next->reserve(n_old + added->size());
    for (size_t k = 0; k < n_old + added->size(); ++k) {
      float th = k < n_old ? prob[k] : added_prob[k - n_old];
      th = used[k] ? std::min(th + p.fade_in * dt, 1.0f) : std::max(th - p.fade_out * dt, 0.0f);
      if (th > 0) {
        next->push_back(k < n_old ? (*points)[k] : (*added)[k - n_old]);
        next_prob.push_back(th);
      }
    }
    points = next;
    prob.swap(next_prob);
    last = stamp;
    return fg;
  }
};

static size_t valid_clusters(const Cloud::Ptr &cloud, const std::vector<char> &fg, const Params &p) {
  pcl::VoxelGrid<pcl::PointXYZ> grid;
  grid.setInputCloud(cloud);
  grid.setLeafSize(p.voxel, p.voxel, p.voxel);
  grid.setSaveLeafLayout(true);
  Cloud::Ptr vox(new Cloud);
  grid.filter(*vox);
  std::vector<char> vfg(vox->size(), 0);
  for (size_t i = 0; i < cloud->size(); ++i) {
    if (!fg[i]) continue;
    const auto &q = (*cloud)[i];
    const int v = grid.getCentroidIndexAt(grid.getGridCoordinates(q.x, q.y, q.z));
    if (v >= 0) vfg[v] = 1;
  }
  pcl::search::KdTree<pcl::PointXYZ>::Ptr tree(new pcl::search::KdTree<pcl::PointXYZ>);
  tree->setInputCloud(vox);
  std::vector<pcl::PointIndices> clusters;
  pcl::EuclideanClusterExtraction<pcl::PointXYZ> ec;
  ec.setClusterTolerance(p.radius);
  ec.setMinClusterSize(1);
  ec.setMaxClusterSize(std::numeric_limits<int>::max());
  ec.setSearchMethod(tree);
  ec.setInputCloud(vox);
  ec.extract(clusters);
  size_t valid = 0;
  for (const auto &c : clusters) {
    size_t n_fg = 0;
    for (int j : c.indices) n_fg += vfg[j];
    if (n_fg > 0 && static_cast<float>(n_fg) >= p.min_fg_share * static_cast<float>(c.indices.size())) ++valid;
  }
  return valid;
}

int main(int argc, char **argv) {
  if (argc != 10) {
    std::fprintf(stderr, "usage: %s FRAMES corr threshold fade_in fade_out initial voxel radius min_fg_share\n",
                 argv[0]);
    return 2;
  }
  Params p{};
  float *fields[] = {&p.corr, &p.threshold, &p.fade_in, &p.fade_out, &p.initial, &p.voxel, &p.radius,
                     &p.min_fg_share};
  for (int k = 0; k < 8; ++k) *fields[k] = std::strtof(argv[2 + k], nullptr);
  std::ifstream in(argv[1], std::ios::binary);
  char magic[4];
  uint32_t n_frames = 0;
  in.read(magic, 4);
  in.read(reinterpret_cast<char *>(&n_frames), 4);
  if (!in || std::memcmp(magic, "RPTF", 4) != 0) {
    std::fprintf(stderr, "%s: not a frames file\n", argv[1]);
    return 2;
  }
  Background bg;
  for (uint32_t f = 0; f < n_frames; ++f) {
    double stamp = 0;
    uint32_t n = 0;
    in.read(reinterpret_cast<char *>(&stamp), 8);
    in.read(reinterpret_cast<char *>(&n), 4);
    std::vector<float> xyz(3 * static_cast<size_t>(n));
    in.read(reinterpret_cast<char *>(xyz.data()), static_cast<std::streamsize>(xyz.size() * 4));
    if (!in) {
      std::fprintf(stderr, "%s: frame %u is cut off\n", argv[1], f);
      return 2;
    }
    Cloud::Ptr cloud(new Cloud);
    cloud->resize(n);
    for (uint32_t i = 0; i < n; ++i) (*cloud)[i] = pcl::PointXYZ(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    auto t0 = std::chrono::steady_clock::now();
    const std::vector<char> fg = bg.process(cloud, stamp, p);
    const double t_bg = ms_since(t0);
    t0 = std::chrono::steady_clock::now();
    const size_t n_valid = valid_clusters(cloud, fg, p);
    const double t_cl = ms_since(t0);
    size_t n_fg = 0;
    for (char v : fg) n_fg += v;
    std::printf("%u %.4f %.4f %zu %zu %zu\n", f, t_bg, t_cl, n_fg, n_valid, bg.points->size());
  }
  return 0;
}
