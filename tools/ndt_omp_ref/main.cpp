// ndt_omp_ref: tier4's MultiGridNormalDistributionsTransform (the NDT of Autoware Universe's
// ndt_scan_matcher) run once on a map and a scan, printing one JSON line, so that plan2pcd's `autoware`
// judge can be compared with it on the same inputs. Built against a checkout of tier4/ndt_omp by build.sh;
// no ndt_omp code is kept here.
//
// usage: ndt_omp_ref --target MAP.pcd --source SCAN.pcd [--init x y z roll pitch yaw] [--deg]
//                    [--resolution 2.0] [--step-size 0.1] [--epsilon 0.01] [--max-iter 30]
//                    [--leaf 0] [--threads 1] [--repeats 1] [--dump-voxels FILE]
// The initial guess is the sensor's pose in the map, R = Rz(yaw) Ry(pitch) Rx(roll), as pcl_ndt_ref reads it.

#include <multigrid_pclomp/multigrid_ndt_omp.h>
#include <multigrid_pclomp/multigrid_ndt_omp_impl.hpp>
#include <multigrid_pclomp/multi_voxel_grid_covariance_omp_impl.hpp>

#include <pcl/console/print.h>
#include <pcl/filters/voxel_grid.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

using PointT = pcl::PointXYZ;
using Cloud = pcl::PointCloud<PointT>;
using Ndt = pclomp::MultiGridNormalDistributionsTransform<PointT, PointT>;

namespace {

[[noreturn]] void usage(const std::string & msg = "") {
  if (!msg.empty()) std::cerr << "error: " << msg << "\n";
  std::cerr << "usage: ndt_omp_ref --target MAP.pcd --source SCAN.pcd [--init x y z roll pitch yaw] [--deg]\n"
               "                   [--resolution 2.0] [--step-size 0.1] [--epsilon 0.01] [--max-iter 30]\n"
               "                   [--leaf 0] [--threads 1] [--repeats 1] [--dump-voxels FILE]\n";
  std::exit(2);
}

double number(const char * s, const std::string & what) {
  char * end = nullptr;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0') usage("bad number for " + what);
  return v;
}

std::string num(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

// A subclass only to reach the voxel grid (a protected member) for --dump-voxels.
class Probe : public Ndt {
 public:
  void dump(const std::string & path) {
    std::ofstream out(path);
    out.precision(17);
    const Cloud centroids = target_cells_.getVoxelPCD();
    std::vector<TargetGridLeafConstPtr> leaves;
    for (const auto & c : centroids.points) {
      target_cells_.radiusSearch(c, 1e-4, leaves);
      for (const auto * leaf : leaves) {
        out << c.x << ' ' << c.y << ' ' << c.z << ' ' << leaf->getPointCount();
        const auto & m = leaf->getMean();
        out << ' ' << m[0] << ' ' << m[1] << ' ' << m[2];
        const auto & ic = leaf->getInverseCov();
        for (int r = 0; r < 3; ++r)
          for (int k = 0; k < 3; ++k) out << ' ' << ic(r, k);
        out << '\n';
      }
    }
  }
};

}  // namespace

int main(int argc, char ** argv) {
  std::string target_path, source_path, dump_path;
  double init[6] = {0, 0, 0, 0, 0, 0};
  double resolution = 2.0, step_size = 0.1, epsilon = 0.01, leaf = 0.0;
  int max_iter = 30, threads = 1, repeats = 1;
  bool deg = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto need = [&](int n) { if (i + n >= argc) usage("missing value for " + a); };
    if (a == "--target") { need(1); target_path = argv[++i]; }
    else if (a == "--source") { need(1); source_path = argv[++i]; }
    else if (a == "--dump-voxels") { need(1); dump_path = argv[++i]; }
    else if (a == "--init") { need(6); for (double & v : init) v = number(argv[++i], a); }
    else if (a == "--resolution") { need(1); resolution = number(argv[++i], a); }
    else if (a == "--step-size") { need(1); step_size = number(argv[++i], a); }
    else if (a == "--epsilon") { need(1); epsilon = number(argv[++i], a); }
    else if (a == "--max-iter") { need(1); max_iter = static_cast<int>(number(argv[++i], a)); }
    else if (a == "--leaf") { need(1); leaf = number(argv[++i], a); }
    else if (a == "--threads") { need(1); threads = static_cast<int>(number(argv[++i], a)); }
    else if (a == "--repeats") { need(1); repeats = std::max(1, static_cast<int>(number(argv[++i], a))); }
    else if (a == "--deg") { deg = true; }
    else usage("unknown argument " + a);
  }
  if (target_path.empty() || source_path.empty()) usage("--target and --source are required");
  if (deg) for (int k = 3; k < 6; ++k) init[k] *= M_PI / 180.0;
  pcl::console::setVerbosityLevel(pcl::console::L_ERROR);

  Cloud::Ptr target(new Cloud), source(new Cloud);
  if (pcl::io::loadPCDFile<PointT>(target_path, *target) < 0 || target->empty()) {
    std::cerr << "error: cannot read target " << target_path << "\n"; return 1;
  }
  if (pcl::io::loadPCDFile<PointT>(source_path, *source) < 0 || source->empty()) {
    std::cerr << "error: cannot read source " << source_path << "\n"; return 1;
  }
  Cloud::Ptr scan = source;
  if (leaf > 0) {
    scan.reset(new Cloud);
    pcl::VoxelGrid<PointT> vg;
    vg.setLeafSize(leaf, leaf, leaf);
    vg.setInputCloud(source);
    vg.filter(*scan);
  }

  using Clock = std::chrono::steady_clock;
  auto ms = [](Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  };
  auto ndt = std::make_shared<Probe>();
  pclomp::NdtParams params = ndt->getParams();
  params.trans_epsilon = epsilon;
  params.step_size = step_size;
  params.resolution = static_cast<float>(resolution);
  params.max_iterations = max_iter;
  params.num_threads = threads;
  ndt->setParams(params);
  auto t0 = Clock::now();
  ndt->setInputTarget(target);
  const double set_target_ms = ms(t0);
  ndt->setInputSource(scan);
  if (!dump_path.empty()) ndt->dump(dump_path);

  const Eigen::Matrix4f guess =
    (Eigen::Translation3f(init[0], init[1], init[2]) * Eigen::AngleAxisf(init[5], Eigen::Vector3f::UnitZ()) *
     Eigen::AngleAxisf(init[4], Eigen::Vector3f::UnitY()) * Eigen::AngleAxisf(init[3], Eigen::Vector3f::UnitX()))
      .matrix();

  std::vector<double> times;
  pclomp::NdtResult result;
  for (int r = 0; r < repeats; ++r) {
    Cloud aligned;
    t0 = Clock::now();
    ndt->align(aligned, guess);
    times.push_back(ms(t0));
    result = ndt->getResult();
  }
  std::sort(times.begin(), times.end());
  const double align_ms = times[times.size() / 2];

  Cloud at_guess;
  pcl::transformPointCloud(*scan, at_guess, guess);
  const double tp_guess = ndt->calculateTransformationProbability(at_guess);
  const double nvtl_guess = ndt->calculateNearestVoxelTransformationLikelihood(at_guess);

  const Eigen::Matrix4f & T = result.pose;
  const Eigen::Matrix3f R = T.block<3, 3>(0, 0);
  const double pitch = std::asin(std::max(-1.0f, std::min(1.0f, -R(2, 0))));
  const double roll = std::atan2(R(2, 1), R(2, 2));
  const double yaw = std::atan2(R(1, 0), R(0, 0));

  std::ostringstream js;
  js << "{\"x\":" << num(T(0, 3)) << ",\"y\":" << num(T(1, 3)) << ",\"z\":" << num(T(2, 3))
     << ",\"roll\":" << num(roll) << ",\"pitch\":" << num(pitch) << ",\"yaw\":" << num(yaw)
     << ",\"iterations\":" << result.iteration_num
     << ",\"transformation_probability\":" << num(result.transform_probability)
     << ",\"nvtl\":" << num(result.nearest_voxel_transformation_likelihood)
     << ",\"tp_at_init\":" << num(tp_guess) << ",\"nvtl_at_init\":" << num(nvtl_guess)
     << ",\"align_ms\":" << num(align_ms) << ",\"set_input_target_ms\":" << num(set_target_ms)
     << ",\"target_points\":" << target->size() << ",\"target_voxels\":" << ndt->getVoxelPCD().size()
     << ",\"source_points_used\":" << scan->size() << ",\"threads\":" << threads
     << ",\"transform\":[";
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) js << (r || c ? "," : "") << num(T(r, c));
  js << "],\"hessian\":[";
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) js << (r || c ? "," : "") << num(result.hessian(r, c));
  js << "],\"positions\":[";
  for (std::size_t k = 0; k < result.transformation_array.size(); ++k) {
    const auto & m = result.transformation_array[k];
    js << (k ? "," : "") << "[" << num(m(0, 3)) << "," << num(m(1, 3)) << "," << num(m(2, 3)) << "]";
  }
  js << "],\"nvtl_array\":[";
  for (std::size_t k = 0; k < result.nearest_voxel_transformation_likelihood_array.size(); ++k)
    js << (k ? "," : "") << num(result.nearest_voxel_transformation_likelihood_array[k]);
  js << "]}";
  std::cout << js.str() << std::endl;
  return 0;
}
