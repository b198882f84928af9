// The Preview node (OpenVDB level sets + ray tracer), the image value type, PNG files and
// the Writer's .png: renders checked pixel by pixel, and one graph run by the real program
// whose PNG is read back with libpng and compared with the image in the cache.
#include <gtest/gtest.h>

#include <tbb/task_arena.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numbers>
#include <sstream>
#include <string>

#include "spillway/database/group_db.hpp"
#include "spillway/preview/png.hpp"
#include "spillway/preview/image.hpp"
#include "spillway/preview/render.hpp"
#include "spillway/mesh.hpp"
#include "spillway/h5.hpp"
#include "spillway/hash.hpp"
#include "spillway/node.hpp"
#include "spillway/particles.hpp"
#include "spillway/registry.hpp"
#include "fake_context.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace spillway;
using spillway::preview::Image;
using spillway::Mesh;

namespace {

using spillway::testing::FakeContext;

const RegisteredNode& registered(const std::string& type) {
  const RegisteredNode* node = Registry::instance().find(type);
  if (node == nullptr) throw std::runtime_error(type + " is not registered");
  return *node;
}

/// The node's defaults, with `overrides` on top.
Params preview_params(const std::map<std::string, ParamValue>& overrides = {}) {
  Params p;
  for (const auto& spec : registered("Preview").spec.params) p.set(spec.name, *spec.default_value);
  for (const auto& [k, v] : overrides) p.set(k, v);
  return p;
}

struct Render {
  std::shared_ptr<const Image> image;
  std::map<std::string, double> metrics;
};

Render render_node(ValuePtr mesh, ValuePtr particles, const std::map<std::string, ParamValue>& overrides = {}) {
  FakeContext ctx;
  ctx.params_ = preview_params(overrides);
  if (mesh) ctx.inputs["mesh"] = std::move(mesh);
  if (particles) ctx.inputs["particles"] = std::move(particles);
  registered("Preview").factory(ctx.params_)->compute(ctx);
  return {std::dynamic_pointer_cast<const Image>(ctx.outputs.at("image")), ctx.metrics};
}

/// A UV sphere of radius r about `centre` (absolute), its origin at `origin`, outward triangles.
std::shared_ptr<Mesh> sphere_mesh(double r, std::array<double, 3> centre, std::array<double, 3> origin, int rings = 32,
                                  int segments = 64) {
  std::vector<float> v;
  std::vector<std::uint32_t> t;
  const auto put = [&](double x, double y, double z) {
    v.push_back(static_cast<float>(centre[0] - origin[0] + x));
    v.push_back(static_cast<float>(centre[1] - origin[1] + y));
    v.push_back(static_cast<float>(centre[2] - origin[2] + z));
  };
  put(0, 0, r);  // north pole: 0
  for (int i = 1; i < rings; ++i) {
    const double theta = std::numbers::pi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * std::numbers::pi * j / segments;
      put(r * std::sin(theta) * std::cos(phi), r * std::sin(theta) * std::sin(phi), r * std::cos(theta));
    }
  }
  put(0, 0, -r);  // south pole
  const auto ring = [&](int i, int j) { return static_cast<std::uint32_t>(1 + (i - 1) * segments + (j % segments)); };
  const auto south = static_cast<std::uint32_t>(1 + (rings - 1) * segments);
  for (int j = 0; j < segments; ++j) t.insert(t.end(), {0, ring(1, j), ring(1, j + 1)});
  for (int i = 1; i < rings - 1; ++i)
    for (int j = 0; j < segments; ++j) {
      t.insert(t.end(), {ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)});
      t.insert(t.end(), {ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)});
    }
  for (int j = 0; j < segments; ++j) t.insert(t.end(), {south, ring(rings - 1, j + 1), ring(rings - 1, j)});
  return std::make_shared<Mesh>(origin, std::move(v), std::move(t));
}

/// A block of particles on a lattice of spacing d, lower corner `lo`, n[k] particles along axis k.
std::shared_ptr<Particles> particle_block(std::array<double, 3> lo, std::array<int, 3> n, double d = 0.02,
                                          std::optional<float> weight = std::nullopt) {
  ParticlesBuilder b;
  std::uint64_t id = 0;
  for (int i = 0; i < n[0]; ++i)
    for (int j = 0; j < n[1]; ++j)
      for (int k = 0; k < n[2]; ++k)
        b.add(id++, {lo[0] + (i + 0.5) * d, lo[1] + (j + 0.5) * d, lo[2] + (k + 0.5) * d}, {0, 0, 0}, std::nullopt,
              weight);
  return std::make_shared<Particles>(std::move(b).build());
}

std::string hash_of(const Value& v) {
  Hasher h;
  v.hash(h);
  return h.hex();
}

using Pixel = std::array<std::uint8_t, 3>;
Pixel centre(const Image& im) {
  return im.pixel(im.width() / 2, im.height() / 2);
}
std::vector<Pixel> corners(const Image& im) {
  const std::size_t w = im.width() - 1, h = im.height() - 1;
  return {im.pixel(0, 0), im.pixel(w, 0), im.pixel(0, h), im.pixel(w, h)};
}

/// The default colour (0.13, 0.42, 0.75) lit by the ambient term alone, per channel, as bytes:
/// a lit pixel is brighter.
double ambient_only_blue() {
  return 255.0 * std::pow(0.25 * std::pow(0.75, 2.2), 1.0 / 2.2);
}

}  // namespace

// ---- The image type and PNG ----------------------------------------------------------------------

TEST(PreviewImage, RoundTripsThroughHdf5) {
  spillway::testing::TempDir dir;
  const Image im(3, 2, {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18});
  EXPECT_EQ(im.pixel(2, 1), (Pixel{16, 17, 18}));
  EXPECT_EQ(im.summary(), "image 3 x 2 RGB8");
  EXPECT_FALSE(im.find_non_finite());
  const Image empty;
  EXPECT_TRUE(empty.empty());
  {
    auto f = h5::File::create(dir / "i.h5");
    auto a = f.create_group("a");
    im.save(a);
    auto b = f.create_group("b");
    empty.save(b);
    f.close();
  }
  auto f = h5::File::open(dir / "i.h5");
  const auto back = load_value("image", f.open_group("a"));
  const auto back_empty = load_value("image", f.open_group("b"));
  EXPECT_EQ(hash_of(*back), hash_of(im));
  EXPECT_EQ(hash_of(*back_empty), hash_of(empty));
  EXPECT_NE(hash_of(im), hash_of(empty));
  EXPECT_EQ(dynamic_cast<const Image&>(*back_empty).width(), 0u);
  EXPECT_THROW(Image(2, 2, std::vector<std::uint8_t>(11)), std::invalid_argument);
  EXPECT_THROW(Image(0, 2, {}), std::invalid_argument);
}

TEST(PreviewImage, PngRoundTripsPixelForPixel) {
  spillway::testing::TempDir dir;
  std::vector<std::uint8_t> rgb(3 * 7 * 5);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<std::uint8_t>((i * 37) % 256);
  const Image im(7, 5, rgb);
  preview::write_png(im, dir / "a.png");
  const std::string bytes = spillway::testing::read_text(dir / "a.png");
  ASSERT_GE(bytes.size(), 8u);
  EXPECT_EQ(bytes.substr(1, 3), "PNG");
  const Image back = preview::read_png(dir / "a.png");
  EXPECT_EQ(back.width(), 7u);
  EXPECT_EQ(back.height(), 5u);
  EXPECT_TRUE(std::equal(back.rgb().begin(), back.rgb().end(), rgb.begin(), rgb.end()));
  EXPECT_THROW(preview::write_png(Image(), dir / "empty.png"), std::invalid_argument);
  spillway::testing::write_text(dir / "not.png", "this is not a PNG file");
  try {
    preview::read_png(dir / "not.png");
    FAIL() << "a text file read as a PNG";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not.png"), std::string::npos) << e.what();
  }
}

// ---- Renders ---------------------------------------------------------------------------------------

TEST(Preview, ASphereIsLitWaterInTheMiddleAndBackgroundAtTheCorners) {
  const auto mesh = sphere_mesh(0.15, {0.5, -0.25, 2.0}, {0.5, -0.25, 2.0});
  const Render r = render_node(mesh, nullptr);
  ASSERT_TRUE(r.image);
  EXPECT_EQ(r.image->width(), 640u);
  EXPECT_EQ(r.image->height(), 360u);
  const Pixel c = centre(*r.image);
  EXPECT_GT(c[2], c[0] + 60) << "water blue: " << int(c[0]) << " " << int(c[1]) << " " << int(c[2]);
  EXPECT_GT(c[2], c[1]);
  EXPECT_GT(c[2], ambient_only_blue() + 20) << "lit by the light, not by the ambient term alone";
  const Render empty = render_node(std::make_shared<Mesh>(), nullptr);
  EXPECT_EQ(corners(*r.image), corners(*empty.image));
  // The auto camera frames the sphere: it fills the height less the 5% margins (0.9 x 360
  // pixels across), up to the perspective and the mesh's facets (a pixel or two).
  const double covered = r.metrics.at("covered_pixels");
  const double disc = std::numbers::pi * std::pow(0.5 * 0.9 * 360, 2);
  EXPECT_GT(covered, 0.9 * disc);
  EXPECT_LT(covered, 1.05 * disc);
  EXPECT_EQ(r.metrics.at("covered_fraction"), covered / (640.0 * 360.0));
  EXPECT_GT(r.metrics.at("triangles_rendered"), 0.0);
  EXPECT_GE(r.metrics.at("render_seconds"), 0.0);
}

TEST(Preview, AParticleBlockAloneRenders) {
  const auto block = particle_block({1.0, 2.0, 0.0}, {20, 10, 8});
  const Render r = render_node(nullptr, block, {{"width", std::int64_t{320}}, {"height", std::int64_t{200}}});
  ASSERT_EQ(r.image->width(), 320u);
  ASSERT_EQ(r.image->height(), 200u);
  const Pixel c = centre(*r.image);
  EXPECT_GT(c[2], c[0] + 60) << int(c[0]) << " " << int(c[1]) << " " << int(c[2]);
  const Render empty = render_node(nullptr, std::make_shared<Particles>(ParticleFields{}),
                                   {{"width", std::int64_t{320}}, {"height", std::int64_t{200}}});
  EXPECT_EQ(corners(*r.image), corners(*empty.image));
  EXPECT_EQ(r.metrics.at("particles_rendered"), 20.0 * 10 * 8);
  EXPECT_GT(r.metrics.at("covered_pixels"), 0.1 * 320 * 200);
  // Particles of weight 0 (faded out of a cross-fade) are not drawn.
  const Render faded = render_node(nullptr, particle_block({1.0, 2.0, 0.0}, {20, 10, 8}, 0.02, 0.0f),
                                   {{"width", std::int64_t{320}}, {"height", std::int64_t{200}}});
  EXPECT_EQ(faded.metrics.at("covered_pixels"), 0.0);
  EXPECT_EQ(hash_of(*faded.image), hash_of(*empty.image));
}

TEST(Preview, AMeshAndParticlesRenderTheirUnion) {
  const auto mesh = sphere_mesh(0.15, {0, 0, 0}, {0, 0, 0});
  const auto block = particle_block({0.2, -0.1, -0.1}, {10, 10, 10});
  // One explicit camera for all three, so that the pictures are comparable.
  const std::map<std::string, ParamValue> camera = {{"camera", std::string("explicit")},
                                                    {"eye", std::vector<double>{0.2, -2.0, 0.6}},
                                                    {"target", std::vector<double>{0.15, 0, 0}}};
  const Render m = render_node(mesh, nullptr, camera), p = render_node(nullptr, block, camera),
               both = render_node(mesh, block, camera);
  const double cm = m.metrics.at("covered_pixels"), cp = p.metrics.at("covered_pixels"),
               cb = both.metrics.at("covered_pixels");
  EXPECT_GT(cm, 0.0);
  EXPECT_GT(cp, 0.0);
  EXPECT_GE(cb, std::max(cm, cp));
  EXPECT_LE(cb, cm + cp);
  EXPECT_GT(cb, 1.05 * std::max(cm, cp));  // side by side: both show
}

TEST(Preview, EmptyInputsGiveTheBackgroundGradient) {
  const Render none = render_node(std::make_shared<Mesh>(), std::make_shared<Particles>(ParticleFields{}));
  const Render mesh_only = render_node(std::make_shared<Mesh>(), nullptr);
  EXPECT_EQ(hash_of(*none.image), hash_of(*mesh_only.image));
  EXPECT_EQ(none.metrics.at("covered_pixels"), 0.0);
  // Top row: background (0.93, 0.94, 0.96); bottom row: 0.8 x that.
  EXPECT_EQ(none.image->pixel(10, 0), (Pixel{237, 240, 245}));
  EXPECT_EQ(none.image->pixel(10, 359), (Pixel{190, 192, 196}));
  // An explicit camera changes nothing when there is nothing to see.
  const Render explicit_camera = render_node(std::make_shared<Mesh>(), nullptr,
                                             {{"camera", std::string("explicit")},
                                              {"eye", std::vector<double>{5, 5, 5}},
                                              {"target", std::vector<double>{0, 0, 0}}});
  EXPECT_EQ(hash_of(*explicit_camera.image), hash_of(*none.image));
}

TEST(Preview, OneAndTwoThreadsGiveTheSameBytes) {
  const auto mesh = sphere_mesh(0.3, {0, 0, 0}, {0, 0, 0}, 64, 128);
  const auto block = particle_block({0.25, -0.2, -0.2}, {30, 20, 20});
  Render one, two;
  tbb::task_arena(1).execute([&] { one = render_node(mesh, block); });
  tbb::task_arena(2).execute([&] { two = render_node(mesh, block); });
  ASSERT_GT(one.metrics.at("covered_pixels"), 1000.0);
  EXPECT_EQ(hash_of(*one.image), hash_of(*two.image));
  EXPECT_EQ(one.metrics.at("triangles_rendered"), two.metrics.at("triangles_rendered"));
  EXPECT_EQ(one.metrics.at("particles_rendered"), two.metrics.at("particles_rendered"));
}

TEST(Preview, ContentFarFromTheOriginRendersAsAtTheOrigin) {
  // The level set and the camera are local to the mesh's origin: the same offsets give the
  // same picture at 1e5 m (absolute float32 coordinates would step by 8 mm there).
  const std::array<double, 3> far{1e5, -2e5, 1e5};
  const Render near_render = render_node(sphere_mesh(0.15, {0, 0, 0}, {0, 0, 0}), nullptr);
  const Render far_render = render_node(sphere_mesh(0.15, far, far), nullptr);
  EXPECT_EQ(hash_of(*near_render.image), hash_of(*far_render.image));
  // An explicit camera at 1e5 m, 1 m from the sphere, still sees it in the middle.
  const Render explicit_far = render_node(sphere_mesh(0.15, far, far), nullptr,
                                          {{"camera", std::string("explicit")},
                                           {"eye", std::vector<double>{far[0], far[1] - 1.0, far[2] + 0.3}},
                                           {"target", std::vector<double>{far[0], far[1], far[2]}}});
  const Pixel c = centre(*explicit_far.image);
  EXPECT_GT(c[2], c[0] + 60);
}

TEST(Preview, AnExplicitCameraLooksWhereItIsTold) {
  const auto mesh = sphere_mesh(0.15, {0, 0, 0}, {0, 0, 0});
  const Render away =
      render_node(mesh, nullptr, {{"eye", std::vector<double>{0, -2, 0}}, {"target", std::vector<double>{0, -3, 0}}});
  EXPECT_EQ(away.metrics.at("covered_pixels"), 0.0);
  // An eye alone (camera auto) looks at the content's centre.
  const Render eye_only = render_node(mesh, nullptr, {{"eye", std::vector<double>{0, -2, 0.5}}});
  const Pixel c = centre(*eye_only.image);
  EXPECT_GT(c[2], c[0] + 60);
  // Farther away, the sphere covers fewer pixels.
  const Render farther = render_node(mesh, nullptr, {{"eye", std::vector<double>{0, -4, 1.0}}});
  EXPECT_LT(farther.metrics.at("covered_pixels"), 0.5 * eye_only.metrics.at("covered_pixels"));
}

TEST(Preview, AGroundReachingBehindTheEyeIsClippedAtTheNearPlane) {
  // Two triangles of a 200 m ground square, the eye 1 m above it looking 10 m ahead: the
  // triangles pass behind the eye, and only their part in front of it may be drawn (projected
  // unclipped, the corners behind the eye would fold across the sky).
  const auto ground = std::make_shared<Mesh>(std::array<double, 3>{0.0, 0.0, 0.0},
                                             std::vector<float>{-100, -100, 0, 100, -100, 0, 100, 100, 0, -100, 100, 0},
                                             std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3});
  const Render r = render_node(ground, nullptr, {{"camera", std::string("explicit")},
                                                 {"eye", std::vector<double>{0, 0, 1}},
                                                 {"target", std::vector<double>{0, 10, 0}}});
  const Render sky = render_node(std::make_shared<Mesh>(), nullptr);
  // The ground's far edge (100 m ahead, a horizontal line on the picture) is atan(0.1) - atan(0.01)
  // above the view axis; the rows below it are ground.
  const double focal = 320.0 / std::tan(20.0 * std::numbers::pi / 180.0);
  const double edge_row = 180.0 - focal * std::tan(std::atan(0.1) - std::atan(0.01));
  EXPECT_NEAR(r.metrics.at("covered_pixels") / 640.0, 360.0 - edge_row, 1.0) << "the ground ends at its far edge";
  for (std::size_t x : {0u, 320u, 639u}) {
    EXPECT_EQ(r.image->pixel(x, 0), sky.image->pixel(x, 0)) << "sky at the top, column " << x;
    EXPECT_NE(r.image->pixel(x, 359), sky.image->pixel(x, 359)) << "ground at the bottom, column " << x;
  }
  // Clipped: (-100,-100)-(100,-100)-(100,100) has one corner in front (a triangle remains), the
  // other two in front (a quadrilateral: two triangles).
  EXPECT_EQ(r.metrics.at("triangles_rendered"), 3.0);
}

TEST(Preview, TheMemoryGuardRefusesWithTheEstimate) {
  const auto mesh = sphere_mesh(0.5, {0, 0, 0}, {0, 0, 0});
  try {
    render_node(mesh, nullptr, {{"width", std::int64_t{16384}}, {"height", std::int64_t{16384}}, {"memory_limit_mb", 64.0}});
    FAIL() << "a 16384 x 16384 picture (~4.9 GB of buffers) was not refused at 64 MB";
  } catch (const NodeError& e) {
    EXPECT_NE(std::string(e.what()).find("would need about"), std::string::npos) << e.what();
    EXPECT_NE(e.hint.find("lower width and height to about"), std::string::npos) << e.hint;
  }
}

// ---- Checks and the Writer -------------------------------------------------------------------------

TEST(PreviewChecks, NoInputConnectedIsAProblemAtLoadTime) {
  const auto& spec = registered("Preview").spec;
  ASSERT_TRUE(spec.check);
  const Params p = preview_params();
  const auto none = spec.check(NodeCheckContext{p, false, {}});
  ASSERT_EQ(none.size(), 1u);
  EXPECT_EQ(none[0].param, "");
  EXPECT_NE(none[0].message.find("neither 'mesh' nor 'particles' is connected"), std::string::npos);
  EXPECT_NE(none[0].hint.find("connect 'mesh'"), std::string::npos);
  EXPECT_TRUE(spec.check(NodeCheckContext{p, false, {{"mesh", "mesh"}}}).empty());
  // camera explicit needs eye and target; a small particle radius is no problem (spheres are drawn
  // exactly, not resampled on voxels).
  const Params explicit_camera = preview_params({{"camera", std::string("explicit")}});
  EXPECT_EQ(spec.check(NodeCheckContext{explicit_camera, false, {{"mesh", "mesh"}}}).size(), 2u);
  const Params small = preview_params({{"particle_radius", 0.001}});
  EXPECT_TRUE(spec.check(NodeCheckContext{small, false, {{"particles", "particles"}}}).empty());
  const Params looking_down = preview_params({{"view_direction", std::vector<double>{0, 0, 2}}});
  EXPECT_EQ(spec.check(NodeCheckContext{looking_down, false, {{"mesh", "mesh"}}}).at(0).param, "view_direction");

  // The real program reports it with the node's place in the file, exit code 2.
  spillway::testing::TempDir dir;
  spillway::testing::write_text(dir / "g.yaml",
                                "spillway: 1\nnodes:\n  look:\n    type: Preview\n"
                                "  write:\n    type: Writer\n    inputs: {value: look.image}\n"
                                "    params: {path: look.png}\noutputs: [write]\n");
  const auto r = spillway::testing::run_spillway({"validate", "g.yaml"}, dir.path(), false);
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("g.yaml:3:3: error: node 'look' (Preview): neither 'mesh' nor 'particles' is connected"),
            std::string::npos)
      << r.err;
}

TEST(PreviewWriter, OnlyImagesGoToPngAndEmptyOnesAreRefused) {
  spillway::testing::TempDir dir;
  const auto write = [&](ValuePtr value, const std::string& name, const std::string& format = "auto") {
    FakeContext ctx;
    ctx.params_.set("path", (dir / name).string());
    ctx.params_.set("format", format);
    ctx.inputs["value"] = std::move(value);
    registered("Writer").factory(ctx.params_)->compute(ctx);
    return ctx;
  };
  try {
    write(sphere_mesh(0.1, {0, 0, 0}, {0, 0, 0}), "m.png");
    FAIL() << "a mesh went to a PNG";
  } catch (const NodeError& e) {
    EXPECT_EQ(std::string(e.what()), "png holds only images, and the input is a mesh");
    EXPECT_EQ(e.hint, "write it to a .ply, .obj or .h5 file instead");
  }
  const auto image = std::make_shared<Image>(2, 1, std::vector<std::uint8_t>{255, 0, 0, 0, 0, 255});
  try {
    write(image, "i.csv");
    FAIL() << "an image went to a CSV";
  } catch (const NodeError& e) {
    EXPECT_EQ(std::string(e.what()), "csv holds only tables, and the input is a image");
    EXPECT_EQ(e.hint, "write it to a .png or .h5 file instead");
  }
  try {
    write(std::make_shared<Image>(), "e.png");
    FAIL() << "an empty image went to a PNG";
  } catch (const NodeError& e) {
    EXPECT_NE(std::string(e.what()).find("is empty (0 x 0)"), std::string::npos) << e.what();
  }
  const FakeContext ok = write(image, "i.png");
  const Image back = preview::read_png(dir / "i.png");
  EXPECT_EQ(hash_of(back), hash_of(*image));
  write(image, "i.dat", "png");  // an explicit format
  EXPECT_EQ(hash_of(preview::read_png(dir / "i.dat")), hash_of(*image));
  // Nothing but the two files: the temporaries were renamed or removed.
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir.path())) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"i.dat", "i.png"}));
  // The load-time check names the parameter that chose the format.
  const auto& spec = registered("Writer").spec;
  Params p;
  p.set("path", (dir / "x.png").string());
  p.set("format", std::string("auto"));
  const auto problems = spec.check(NodeCheckContext{p, false, {{"value", "mesh"}}});
  ASSERT_EQ(problems.size(), 1u);
  EXPECT_EQ(problems[0].param, "path");
  EXPECT_EQ(problems[0].message, "png holds only images, and the input is a mesh");
}

// ---- The real program --------------------------------------------------------------------------------

TEST(PreviewGraph, APngOfAFrameMatchesTheCachedImage) {
  // A blob of particles replayed by FrameAssembly, meshed, and previewed (mesh and particles
  // together), written as a PNG by the real program; the PNG read back with libpng holds the
  // very pixels of the Preview's cache entry. A run with one thread writes the same bytes.
  using spillway::database::Group;
  spillway::testing::TempDir dir;
  std::vector<Group> groups;
  for (int gi = 0; gi < 2; ++gi) {
    Group g;
    const std::size_t frames = 30;
    g.first_frame = 3 * gi;
    g.capture_frame = g.first_frame + 15;
    std::vector<std::array<float, 3>> places;
    for (int i = -5; i < 5; ++i)
      for (int j = -4; j < 4; ++j)
        for (int k = -3; k < 3; ++k) places.push_back({(i + 0.5f) * 0.02f, (j + 0.5f) * 0.02f, (k + 0.5f) * 0.02f});
    const std::size_t n = places.size();
    for (std::size_t i = 0; i < n; ++i) g.ids.push_back(1000 * gi + i);
    g.trajectory.resize(frames * n * 3);
    g.alive.assign(frames * n, 1);
    g.velocity_at_capture.assign(3 * n, 0.0f);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t r = 0; r < frames; ++r) {
        float* x = &g.trajectory[3 * (r * n + i)];
        x[0] = places[i][0] + 0.01f * (static_cast<float>(r) - 15.0f);
        x[1] = places[i][1];
        x[2] = places[i][2];
      }
    groups.push_back(std::move(g));
  }
  {
    const spillway::database::GroupDB db({2.0, 0.2, 0.1}, {1.8, -0.2, -0.1}, {2.2, 0.6, 0.3}, 30.0, "test",
                                         std::move(groups));
    auto f = h5::File::create(dir / "db.h5");
    db.save(f);
  }
  spillway::testing::write_text(
      dir / "g.yaml",
      "spillway: 1\nframes: 4\nnodes:\n"
      "  db:\n    type: GroupDB\n    params: {file: db.h5}\n"
      "  similarity:\n    type: Similarity\n    inputs: {db: db.db}\n"
      "  sequence:\n    type: MarkovSequencer\n    inputs: {db: db.db, similarity: similarity.similarity}\n"
      "  frames:\n    type: FrameAssembly\n    inputs: {db: db.db, sequence: sequence.sequence}\n"
      "  surface:\n    type: MarchingCubes\n    inputs: {particles: frames.particles}\n"
      "  look:\n    type: Preview\n    inputs: {mesh: surface.mesh, particles: frames.particles}\n"
      "    params: {width: 200, height: 120, particle_radius: 0.006}\n"
      "  png:\n    type: Writer\n    inputs: {value: look.image}\n    params: {path: \"out/look.{frame:04d}.png\"}\n"
      "outputs: [png]\n");
  const auto r =
      spillway::testing::run_spillway({"run", "g.yaml", "--cache-dir", "cache", "--quiet"}, dir.path(), false);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_TRUE(fs::exists(dir / "out/look.0004.png")) << r.err;
  const Image png = preview::read_png(dir / "out/look.0004.png");
  EXPECT_EQ(png.width(), 200u);
  EXPECT_EQ(png.height(), 120u);

  // The Preview's cache entry: one (one frame), its image in data.h5's group "image".
  std::vector<fs::path> entries;
  for (const auto& e : fs::directory_iterator(dir / "cache/Preview"))
    if (e.is_directory() && e.path().filename().string()[0] != '.') entries.push_back(e.path());
  ASSERT_EQ(entries.size(), 1u);
  auto f = h5::File::open(entries[0] / "data.h5");
  const auto cached = load_value("image", f.open_group("image"));
  const auto& image = dynamic_cast<const Image&>(*cached);
  EXPECT_EQ(hash_of(image), hash_of(png));
  // Water is in the picture, and the background at its corners.
  std::size_t blue = 0;
  for (std::size_t y = 0; y < png.height(); ++y)
    for (std::size_t x = 0; x < png.width(); ++x) {
      const Pixel p = png.pixel(x, y);
      if (p[2] > p[0] + 60) ++blue;
    }
  EXPECT_GT(blue, 200u * 120u / 10);
  EXPECT_EQ(png.pixel(0, 0), (Pixel{237, 240, 245}));

  const std::string first = spillway::testing::read_text(dir / "out/look.0004.png");
  const auto again = spillway::testing::run_spillway({"run", "g.yaml", "--cache", "off", "--threads", "1", "--quiet"},
                                                     dir.path(), false);
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_EQ(spillway::testing::read_text(dir / "out/look.0004.png"), first);
}
