// Checkpoints, restore and fork through the service layer (SessionManager and Session, no
// socket): continuing from a checkpoint is bitwise identical to never having stopped, for every
// kind of scene (summation and continuity density, delta-SPH, shifting, each viscosity, solid
// walls, reflecting walls, periodic axes, 2D and 3D, probes), across the re-sorts of the next
// steps and across thread counts; a fork is a bitwise branch; a diverged session stays
// diverged; every single-byte corruption, every truncation and every inconsistent content is
// refused with an error naming what is wrong; restore and fork are held to the limits.
#include "server/service/checkpoint.h"

#include <gtest/gtest.h>

#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_format.h"
#include "server/scenes/example_scenes.h"
#include "server/service/memory_estimate.h"
#include "server/convert/convert.h"
#include "server/service/session_manager.h"

namespace sph::service {
namespace {

constexpr double kForever = std::numeric_limits<double>::infinity();

Limits roomy_limits() {
  Limits l;
  l.max_total_bytes = int64_t{16} << 30;
  return l;
}

// Everything a client can see of a session, to compare bit for bit.
struct Seen {
  std::shared_ptr<const FrameData> frame;  // every field, fluid and solids
  v1::Diagnostics diagnostics;             // less the wall time
  v1::Diagnosis diagnosis;
  v1::ProbeSamples probes;  // all kept
  CheckpointFile file;      // the checkpoint's header (less provenance) and sections
  std::string bytes;        // the file file's views point into
};

Seen see(Session* s) {
  Seen out;
  FieldMask all;
  all.position = all.velocity = all.density = all.pressure = all.kind = all.id = true;
  all.solids = true;
  out.frame = s->snapshot(all);
  const v1::Session d = s->describe(false);
  out.diagnostics = d.diagnostics();
  out.diagnostics.clear_step_wall_seconds();
  out.diagnosis = d.diagnosis();
  s->probe_samples(0, std::numeric_limits<int64_t>::max(), &out.probes);
  out.bytes = s->checkpoint("test");
  auto file = read_checkpoint_file(out.bytes);
  EXPECT_TRUE(file.ok()) << file.status();
  if (file.ok()) out.file = *std::move(file);
  return out;
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0;
}

void expect_same(const Seen& a, const Seen& b, const std::string& what) {
  SCOPED_TRACE(what);
  const FrameData& fa = *a.frame;
  const FrameData& fb = *b.frame;
  EXPECT_EQ(fa.step, fb.step);
  EXPECT_EQ(std::memcmp(&fa.time, &fb.time, sizeof fa.time), 0);
  ASSERT_EQ(fa.num_particles, fb.num_particles);
  EXPECT_TRUE(same_bits(fa.position, fb.position)) << "position";
  EXPECT_TRUE(same_bits(fa.velocity, fb.velocity)) << "velocity";
  EXPECT_TRUE(same_bits(fa.density, fb.density)) << "density";
  EXPECT_TRUE(same_bits(fa.pressure, fb.pressure)) << "pressure";
  EXPECT_TRUE(same_bits(fa.kind, fb.kind)) << "kind";
  EXPECT_TRUE(same_bits(fa.id, fb.id)) << "id";
  EXPECT_EQ(a.diagnostics.SerializeAsString(), b.diagnostics.SerializeAsString())
      << a.diagnostics.DebugString() << " vs " << b.diagnostics.DebugString();
  EXPECT_EQ(a.diagnosis.SerializeAsString(), b.diagnosis.SerializeAsString());
  EXPECT_EQ(a.probes.SerializeAsString(), b.probes.SerializeAsString());
  // The complete state: every section, and the header less its provenance and wall times.
  EXPECT_EQ(a.file.sections.size(), b.file.sections.size());
  for (const auto& [name, bytes] : a.file.sections) {
    ASSERT_TRUE(b.file.sections.count(name)) << name;
    EXPECT_TRUE(bytes == b.file.sections.at(name)) << "section " << name;
  }
  auto strip = [](v1::CheckpointHeader h) {
    h.clear_session();
    h.clear_create_time();
    h.clear_session_parent();
    h.clear_session_parent_step();
    h.clear_session_create_time();
    h.clear_total_wall_seconds();
    h.mutable_diagnostics()->clear_step_wall_seconds();
    return h.SerializeAsString();
  };
  EXPECT_EQ(strip(a.file.header), strip(b.file.header));
}

std::shared_ptr<Session> create_or_die(SessionManager* m, const Scene& scene) {
  auto s = m->create(convert::scene_to_proto(scene));
  EXPECT_TRUE(s.ok()) << s.status();
  if (!s.ok()) std::abort();
  return *s;
}

void advance(Session* s, int64_t steps) {
  const AdvanceResult r = s->advance(steps, kForever, nullptr);
  ASSERT_EQ(r.steps, steps) << s->diagnosis().message();
}

// Runs N + M steps in one session, and N steps, a checkpoint, a restore into another server
// (with `restore_threads` threads per session instead of 1), M steps; everything must be the
// same bits. Returns whether the M steps' sorts changed the particles' order from the one the
// checkpoint kept.
bool expect_continues_bitwise(const Scene& scene, int64_t n, int64_t m, const std::string& what,
                              int restore_threads = 1) {
  SessionManager one(roomy_limits(), 1), two(roomy_limits(), restore_threads);
  auto straight = create_or_die(&one, scene);
  advance(straight.get(), n + m);

  auto before = create_or_die(&one, scene);
  advance(before.get(), n);
  const std::string file = before->checkpoint("test");
  auto restored = two.restore(file);
  EXPECT_TRUE(restored.ok()) << what << ": " << restored.status();
  if (!restored.ok()) return false;
  // Right after the restore it reads as the original did.
  expect_same(see(before.get()), see(restored->get()), what + ", at the checkpoint");
  const Seen at_checkpoint = see(restored->get());
  advance(restored->get(), m);
  const Seen after = see(restored->get());
  expect_same(see(straight.get()), after, what + ", after the checkpoint");
  EXPECT_EQ((*restored)->describe(false).parent(), before->name());
  EXPECT_EQ((*restored)->describe(false).parent_step(), n);
  return at_checkpoint.file.sections.at("id") != after.file.sections.at("id");
}

Scene with_probes(Scene s) {
  s.probes.push_back({"p_wall", PressureProbe{{0.05, 0.2, 0}}});
  s.probes.push_back({"height", WaterHeightProbe{{0.3, 0.5, 0}}});
  s.probes.push_back({"front", FrontProbe{}});
  s.probes.push_back({"ke", KineticEnergyProbe{}});
  s.probe_every_steps = 3;
  return s;
}

Scene dam_break(double spacing = 0.05) {
  scenes::DamBreakOptions o;
  o.spacing = spacing;
  return scenes::dam_break_2d(o);
}

Scene taylor_green() {
  auto s = convert::scene_from_json(R"({
    "dimension": 2, "domain": {"lo": {"x": 0, "y": 0}, "hi": {"x": 1, "y": 1}},
    "periodic": [true, true, false], "particle_spacing": 0.05, "support_factor": 3,
    "gravity": {"x": 0, "y": 0, "z": 0},
    "fluid": {"rest_density": 1, "equation_of_state": {"tait": {"gamma": 1, "sound_speed": 10}},
              "clamp_negative_pressure": false,
              "viscosity": {"laminar": {"kinematic_viscosity": 0.01}},
              "density": {"continuity": {"diffusion": 0.1}}, "shifting": {"coefficient": 4}},
    "fluid_blocks": [{"shape": {"box": {"lo": {"x": 0, "y": 0}, "hi": {"x": 1, "y": 1}}},
                      "taylor_green": {"speed": 1, "wavelength": 1}}]})");
  EXPECT_TRUE(s.ok()) << s.status();
  return *s;
}

TEST(CheckpointContinues, SummationDensitySolidWallsArtificialViscosityProbes) {
  // Restored on a server with 2 threads per session: the engine's bits do not depend on it.
  expect_continues_bitwise(with_probes(dam_break()), 20, 20, "dam break with probes", 2);
}

TEST(CheckpointContinues, LaminarViscosityNoSlipWalls) {
  Scene s = dam_break();
  s.fluid.viscosity = LaminarViscosityParams{.kinematic_viscosity = 0.01};
  s.boundary.no_slip = true;
  expect_continues_bitwise(s, 20, 20, "laminar, no-slip");
}

TEST(CheckpointContinues, ContinuityDensityDeltaSphShifting) {
  Scene s = with_probes(dam_break());
  s.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  s.fluid.shifting = ParticleShiftingParams{.coefficient = 4};
  expect_continues_bitwise(s, 20, 20, "continuity, delta-SPH, shifting", 2);
}

// Water falling out through an open floor: the checkpoint holds only the particles that are
// left (fewer rows than the model's fluid count), and the restored run removes the rest as the
// original does.
TEST(CheckpointContinues, OpenFloorAfterParticlesLeft) {
  auto s = convert::scene_from_json(R"({
    "dimension": 2, "domain": {"lo": {"x": 0, "y": 0}, "hi": {"x": 1, "y": 1}},
    "particle_spacing": 0.05, "gravity": {"x": 0, "y": -9.81, "z": 0},
    "open_faces": [false, false, true],
    "fluid": {"equation_of_state": {"tait": {"gamma": 7, "sound_speed": 35}},
              "viscosity": {"artificial": {"alpha": 0.05}},
              "density": {"continuity": {"diffusion": 0.1}}},
    "fluid_blocks": [{"shape": {"box": {"lo": {"x": 0.25, "y": 0}, "hi": {"x": 0.75, "y": 0.5}}}}],
    "probes": [{"name": "ke", "kind": {"kinetic_energy": {}}}]})");
  ASSERT_TRUE(s.ok()) << s.status();
  SessionManager one(roomy_limits(), 1);
  auto probe = create_or_die(&one, *s);
  advance(probe.get(), 200);
  const int64_t removed = probe->describe(false).diagnostics().num_removed();
  ASSERT_GT(removed, 0) << "the floor let nothing out in 200 steps";
  ASSERT_LT(removed, 100) << "the column left too soon for the test";
  // A frame holds the particles left, in increasing id order, each with its own id; the solid
  // particles are numbered on from the scene's fluid count.
  const int64_t n_model = probe->facts().num_fluid();
  const Seen seen = see(probe.get());
  const FrameData& f = *seen.frame;
  ASSERT_EQ(f.num_fluid, n_model - removed);
  ASSERT_EQ(f.id.size(), static_cast<size_t>(f.num_particles));
  for (int64_t k = 1; k < f.num_fluid; ++k) ASSERT_LT(f.id[k - 1], f.id[k]) << "row " << k;
  ASSERT_LT(f.id[f.num_fluid - 1], static_cast<uint32_t>(n_model));
  ASSERT_EQ(f.id[f.num_fluid], static_cast<uint32_t>(n_model)) << "the first solid particle";
  for (int64_t k = 0; k < f.num_fluid; ++k) ASSERT_GE(f.position[2 * k + 1], 0.0);
  EXPECT_EQ(seen.file.sections.at("id").size(), f.num_fluid * sizeof(uint32_t))
      << "the checkpoint keeps the particles left";
  expect_continues_bitwise(*s, 200, 60, "open floor");
}

TEST(CheckpointContinues, OpenFloorAfterEveryFluidParticleLeft) {
  // A checkpoint of a run with no fluid left has empty particle sections; restoring it must
  // give the same (empty) run, and stepping on must work (the checkpoint fuzzer found a null
  // pointer passed to memcpy here).
  auto s = convert::scene_from_json(R"({
    "dimension": 2, "domain": {"lo": {"x": 0, "y": 0}, "hi": {"x": 1, "y": 1}},
    "particle_spacing": 0.05, "gravity": {"x": 0, "y": -30, "z": 0},
    "open_faces": [false, false, true],
    "fluid": {"equation_of_state": {"tait": {"gamma": 7, "sound_speed": 35}},
              "viscosity": {"artificial": {"alpha": 0.05}}},
    "fluid_blocks": [{"shape": {"box": {"lo": {"x": 0.4, "y": 0}, "hi": {"x": 0.6, "y": 0.1}}}}],
    "probes": [{"name": "ke", "kind": {"kinetic_energy": {}}}]})");
  ASSERT_TRUE(s.ok()) << s.status();
  SessionManager one(roomy_limits(), 1), two(roomy_limits(), 1);
  auto run = create_or_die(&one, *s);
  const int64_t n_model = run->facts().num_fluid();
  int64_t steps = 0;
  while (run->describe(false).diagnostics().num_removed() < n_model && steps < 2000) {
    advance(run.get(), 10);
    steps += 10;
  }
  ASSERT_EQ(run->describe(false).diagnostics().num_removed(), n_model)
      << "the floor kept some water for " << steps << " steps";
  const std::string file = run->checkpoint("empty");
  EXPECT_EQ(read_checkpoint_file(file)->sections.at("position").size(), 0u);
  auto restored = two.restore(file);
  ASSERT_TRUE(restored.ok()) << restored.status();
  expect_same(see(run.get()), see(restored->get()), "no fluid left, at the checkpoint");
  advance(run.get(), 5);
  advance(restored->get(), 5);
  expect_same(see(run.get()), see(restored->get()), "no fluid left, 5 steps on");
}

TEST(CheckpointContinues, PeriodicTaylorGreenWithEveryContinuityTerm) {
  expect_continues_bitwise(taylor_green(), 20, 20, "periodic Taylor-Green");
}

TEST(CheckpointContinues, ReflectingWallsNoSolids) {
  // Blocks thrown at 5-20 m/s: the steps after the checkpoint move particles across cells.
  EXPECT_TRUE(expect_continues_bitwise(scenes::lecture_demo(), 15, 15, "lecture demo"))
      << "no re-sort after the checkpoint";
}

TEST(CheckpointContinues, RightBeforeAStepWhoseSortReordersTheParticles) {
  // The checkpoint keeps the order the last sort left; the next step's stable sort starts from
  // it. Find a step k whose successor's sort changes the order, and checkpoint right at k.
  Scene scene = dam_break();
  scene.fluid_blocks[0].velocity = {3, -1, 0};
  SessionManager m(roomy_limits(), 1);
  auto probe = create_or_die(&m, scene);
  advance(probe.get(), 5);
  std::string ids = std::string(read_checkpoint_file(probe->checkpoint("t"))->sections.at("id"));
  int64_t k = -1;
  for (int64_t step = 6; step < 60 && k < 0; ++step) {
    advance(probe.get(), 1);
    const std::string now(read_checkpoint_file(probe->checkpoint("t"))->sections.at("id"));
    if (now != ids) k = step - 1;
    ids = now;
  }
  ASSERT_GE(k, 5) << "no step re-sorted the particles";
  EXPECT_TRUE(expect_continues_bitwise(scene, k, 1, "one step across a re-sort"));
  EXPECT_TRUE(expect_continues_bitwise(scene, k, 20, "twenty steps across a re-sort"));
}

TEST(CheckpointContinues, ThreeDimensionsWendlandObstacle) {
  scenes::DamBreakOptions o;
  o.spacing = 0.1;
  o.viscosity = LaminarViscosityParams{.kinematic_viscosity = 0.01};
  Scene s = scenes::dam_break_3d(o, true);
  s.kernel = WendlandC2Params{};
  expect_continues_bitwise(s, 8, 8, "3D dam break, Wendland, obstacle");
}

// Bodies: their poses, velocities and last forces are state proper (the "body_state" section,
// compared bit for bit with every other section by expect_same).
TEST(CheckpointContinues, DynamicAndKinematicBodies2d) {
  Scene s = dam_break();
  BodySpec box;
  box.shape = BodyBoxShape{.size = {0.3, 0.2, 0}};
  box.center = {0.3, 0.5, 0};
  box.rotation = {0, 0, 0.2};
  box.motion = DynamicBody{.density = 600, .angular_velocity = {0, 0, 1}};
  s.bodies.push_back(box);
  BodySpec paddle;
  paddle.name = "paddle";
  paddle.shape = BodySphereShape{.radius = 0.15};
  paddle.center = {0.7, 1.0, 0};
  paddle.motion =
      KinematicBody{.angular_velocity = {0, 0, 2}, .amplitude = {0.05, 0, 0}, .frequency = 2};
  s.bodies.push_back(paddle);
  expect_continues_bitwise(s, 20, 20, "2D dynamic and kinematic bodies", 2);
}

TEST(CheckpointContinues, SpinningDynamicBody3d) {
  scenes::DamBreakOptions o;
  o.spacing = 0.1;
  Scene s = scenes::dam_break_3d(o, false);
  BodySpec b;
  b.shape = BodyBoxShape{.size = {0.3, 0.2, 0.2}};
  b.center = {0.5, 0.5, 0.5};
  b.rotation = {0.1, 0.2, 0.3};
  b.motion = DynamicBody{.density = 700, .angular_velocity = {1, -1, 0.5}};
  s.bodies.push_back(b);
  expect_continues_bitwise(s, 8, 8, "3D spinning dynamic body");
}

TEST(CheckpointContinues, FromStepZero) {
  // No densities yet (summation) or the initial ones (continuity); no pressures.
  expect_continues_bitwise(with_probes(dam_break()), 0, 10, "summation from t = 0");
  Scene s = dam_break();
  s.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  expect_continues_bitwise(s, 0, 10, "continuity from t = 0");
}

TEST(CheckpointContinues, AcrossManyCheckpointsInARow) {
  // Checkpoint and restore after every 5 steps: still the uninterrupted run.
  SessionManager m(roomy_limits(), 1);
  const Scene scene = with_probes(dam_break());
  auto straight = create_or_die(&m, scene);
  advance(straight.get(), 30);
  auto hop = create_or_die(&m, scene);
  for (int k = 0; k < 6; ++k) {
    advance(hop.get(), 5);
    auto next = m.restore(hop->checkpoint("test"));
    ASSERT_TRUE(next.ok()) << next.status();
    ASSERT_TRUE(m.remove(hop->name()).ok());
    hop = *next;
  }
  expect_same(see(straight.get()), see(hop.get()), "six hops");
}

TEST(CheckpointContinues, AStreamsProbeCursorAndSampleLog) {
  // The frame stream's next frame carries the same probe samples after a restore.
  SessionManager m(roomy_limits(), 1);
  auto a = create_or_die(&m, with_probes(dam_break()));
  FieldMask pos;
  pos.position = true;
  a->snapshot(pos, SnapshotProbes::kSinceLastFrame);  // cursor after sample 0
  advance(a.get(), 7);                                // samples at 3 and 6 pending
  auto b = m.restore(a->checkpoint("test"));
  ASSERT_TRUE(b.ok()) << b.status();
  const auto fa = a->snapshot(pos, SnapshotProbes::kSinceLastFrame);
  const auto fb = (*b)->snapshot(pos, SnapshotProbes::kSinceLastFrame);
  EXPECT_EQ(fa->probes.steps_size(), 2);
  EXPECT_EQ(fa->probes.SerializeAsString(), fb->probes.SerializeAsString());
}

TEST(CheckpointContinues, ProbeLogLongerThanTheRestoringServerKeeps) {
  Limits small = roomy_limits();
  small.max_probe_samples = 4;
  SessionManager big(roomy_limits(), 1), little(small, 1);
  Scene scene = with_probes(dam_break());
  scene.probe_every_steps = 1;
  auto a = create_or_die(&big, scene);
  advance(a.get(), 10);  // 11 samples
  auto b = little.restore(a->checkpoint("test"));
  ASSERT_TRUE(b.ok()) << b.status();
  v1::ProbeSamples pa, pb;
  a->probe_samples(0, 100, &pa);
  (*b)->probe_samples(0, 100, &pb);
  ASSERT_EQ(pb.steps_size(), 4);
  EXPECT_EQ(pb.samples_dropped(), 7);
  EXPECT_EQ(pb.first_sample(), 7);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(pb.steps(i), pa.steps(7 + i));
  advance(b->get(), 2);
  (*b)->probe_samples(0, 100, &pb);
  ASSERT_EQ(pb.steps_size(), 4);
  EXPECT_EQ(pb.steps(3), 12);
  EXPECT_EQ(pb.samples_dropped(), 9);
}

TEST(Fork, BranchesBitwiseAndLeavesTheOriginalAlone) {
  SessionManager m(roomy_limits(), 1);
  Scene scene = with_probes(dam_break());
  scene.fluid.density = ContinuityDensityParams{.diffusion = 0.1};
  auto straight = create_or_die(&m, scene);
  advance(straight.get(), 40);
  auto original = create_or_die(&m, scene);
  advance(original.get(), 15);
  const Seen at_fork = see(original.get());
  auto branch = m.fork(original->name(), "branch-1");
  ASSERT_TRUE(branch.ok()) << branch.status();
  EXPECT_EQ((*branch)->name(), "sessions/branch-1");
  EXPECT_EQ((*branch)->describe(false).parent(), original->name());
  EXPECT_EQ((*branch)->describe(false).parent_step(), 15);
  advance(branch->get(), 25);
  expect_same(at_fork, see(original.get()), "the original, untouched by its branch");
  expect_same(see(straight.get()), see(branch->get()), "the branch");
  advance(original.get(), 25);
  expect_same(see(straight.get()), see(original.get()), "the original, stepped on");
  EXPECT_EQ(m.fork("sessions/nope").status().code(), absl::StatusCode::kNotFound);
}

TEST(Checkpoint, ADivergedSessionStaysDivergedWithItsDiagnosis) {
  SessionManager m(roomy_limits(), 1);
  Scene scene = dam_break();
  scene.time_step = FixedTimeStep{.dt = 0.01};  // about 20x the acoustic limit
  auto a = create_or_die(&m, scene);
  a->advance(1000, kForever, nullptr);
  ASSERT_TRUE(a->diverged());
  auto b = m.restore(a->checkpoint("test"));
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_TRUE((*b)->diverged());
  EXPECT_EQ((*b)->diagnosis().SerializeAsString(), a->diagnosis().SerializeAsString());
  EXPECT_FALSE(a->diagnosis().message().empty());
  expect_same(see(a.get()), see(b->get()), "diverged");
  const AdvanceResult r = (*b)->advance(10, kForever, nullptr);
  EXPECT_EQ(r.steps, 0);
  EXPECT_EQ(r.reason, StopReason::kDiverged);
  (*b)->reset();  // and a reset starts it over like the original
  a->reset();
  advance(a.get(), 1);
  advance(b->get(), 1);
  expect_same(see(a.get()), see(b->get()), "reset after restore");
}

// --- The file: sizes, corruption, truncation, forged content. ---

class CheckpointFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    session_ = create_or_die(&manager_, with_probes(dam_break(0.1)));
    advance(session_.get(), 6);
    file_ = session_->checkpoint("test");
  }
  absl::Status restore(const std::string& bytes) { return manager_.restore(bytes).status(); }
  // The file re-assembled (with fresh CRCs) from its header and sections after `edit` changes
  // them: an intact container with the content edit made.
  std::string forge(
      const std::function<void(v1::CheckpointHeader*, std::map<std::string, std::string>*)>& edit) {
    auto f = read_checkpoint_file(file_);
    EXPECT_TRUE(f.ok());
    v1::CheckpointHeader h = f->header;
    std::map<std::string, std::string> sections;
    for (const auto& [name, bytes] : f->sections) sections[name] = std::string(bytes);
    edit(&h, &sections);
    std::vector<SectionBytes> list;
    for (const v1::CheckpointSection& s : h.sections()) {
      if (!sections.count(s.name())) continue;
      const std::string& b = sections.at(s.name());
      const int64_t row = s.components() * (s.dtype() == "u32" ? 4 : 8);
      list.push_back(
          {s.name(), s.dtype(), s.components(), static_cast<int64_t>(b.size()) / row, b});
    }
    return assemble_checkpoint(h, list);
  }
  SessionManager manager_{roomy_limits(), 1};
  std::shared_ptr<Session> session_;
  std::string file_;
};

::testing::AssertionResult RefusedWith(const absl::Status& st, const std::string& text) {
  if (st.ok()) return ::testing::AssertionFailure() << "accepted";
  if (st.code() != absl::StatusCode::kInvalidArgument ||
      !absl::StartsWith(st.message(), "checkpoint: ") || !absl::StrContains(st.message(), text)) {
    return ::testing::AssertionFailure()
           << st << " (wanted INVALID_ARGUMENT with \"" << text << "\")";
  }
  return ::testing::AssertionSuccess();
}

TEST_F(CheckpointFileTest, LayoutAsDocumented) {
  ASSERT_GE(file_.size(), kCheckpointPreambleBytes);
  EXPECT_EQ(std::memcmp(file_.data(), "SPHCKPT\0", 8), 0);
  uint32_t version;
  std::memcpy(&version, file_.data() + 8, 4);
  EXPECT_EQ(version, 2u);
  auto f = read_checkpoint_file(file_);
  ASSERT_TRUE(f.ok()) << f.status();
  const v1::CheckpointHeader& h = f->header;
  EXPECT_EQ(h.session(), session_->name());
  EXPECT_EQ(h.step(), 6);
  EXPECT_EQ(h.num_fluid(), session_->facts().num_fluid());
  EXPECT_TRUE(h.has_pressure());
  EXPECT_EQ(h.probe_names_size(), 4);
  EXPECT_EQ(h.probe_samples_total(), 3);  // steps 0, 3, 6
  uint64_t h_size;
  std::memcpy(&h_size, file_.data() + 16, 8);
  const uint64_t data_start = (24 + h_size + 7) / 8 * 8;
  EXPECT_EQ(file_.size(), data_start + h.data_bytes());
  std::vector<std::string> names;
  for (const auto& s : h.sections()) {
    names.push_back(s.name());
    EXPECT_EQ(s.offset() % 8, 0) << s.name();
    EXPECT_EQ((data_start + s.offset()) % 8, 0u) << s.name();
  }
  EXPECT_EQ(names, (std::vector<std::string>{"position", "velocity", "id", "density", "probe_step",
                                             "probe_time", "probe_value"}));
  // Per fluid particle: 2 x 2 doubles, a u32 id and a double density.
  const int64_t n = h.num_fluid();
  EXPECT_EQ(f->sections.at("position").size(), static_cast<size_t>(n) * 16);
  EXPECT_EQ(f->sections.at("id").size(), static_cast<size_t>(n) * 4);
  EXPECT_LT(file_.size(), static_cast<size_t>(n) * 44 + 16384);
}

TEST_F(CheckpointFileTest, EverySingleByteCorruptionIsRefused) {
  for (size_t i = 0; i < file_.size(); ++i) {
    std::string bad = file_;
    bad[i] ^= 0x01;
    const absl::Status st = read_checkpoint_file(bad).status();
    ASSERT_FALSE(st.ok()) << "a flip at byte " << i << " of " << file_.size() << " passed";
    ASSERT_EQ(st.code(), absl::StatusCode::kInvalidArgument) << st;
    ASSERT_TRUE(absl::StartsWith(st.message(), "checkpoint: ")) << st;
  }
}

TEST_F(CheckpointFileTest, CorruptionNamesWhereItIs) {
  std::string magic = file_;
  magic[2] = 'X';
  EXPECT_TRUE(RefusedWith(restore(magic), "not a sphd checkpoint"));
  std::string crc = file_;
  crc[12] ^= 0x40;
  EXPECT_TRUE(RefusedWith(restore(crc), "the header (bytes 24 to"));
  std::string header = file_;
  header[30] ^= 0x40;
  EXPECT_TRUE(RefusedWith(restore(header), "is corrupt: its CRC-32"));
  std::string length = file_;
  length[22] = 0x7f;  // a header of ~ 2^48 bytes
  EXPECT_TRUE(RefusedWith(restore(length), "over the 16777216-byte limit"));
  auto f = read_checkpoint_file(file_);
  ASSERT_TRUE(f.ok());
  uint64_t h_size;
  std::memcpy(&h_size, file_.data() + 16, 8);
  const uint64_t data_start = (24 + h_size + 7) / 8 * 8;
  for (const v1::CheckpointSection& s : f->header.sections()) {
    std::string b = file_;
    b[data_start + s.offset() + s.length() / 2] ^= 0x10;
    EXPECT_TRUE(RefusedWith(restore(b), "(\"" + s.name() + "\") (bytes "));
  }
  std::string version = file_;
  version[8] = 3;
  EXPECT_TRUE(RefusedWith(restore(version),
                          "format version 3; this server reads version 2 (written by a newer"));
}

TEST_F(CheckpointFileTest, TruncationAndTrailingBytes) {
  uint64_t h_size;
  std::memcpy(&h_size, file_.data() + 16, 8);
  for (size_t n : {size_t{0}, size_t{5}, size_t{23}}) {
    EXPECT_TRUE(RefusedWith(restore(file_.substr(0, n)), "shorter than the 24-byte preamble")) << n;
  }
  for (size_t n : {size_t{24}, static_cast<size_t>(24 + h_size - 1)}) {
    EXPECT_TRUE(RefusedWith(restore(file_.substr(0, n)), "truncated: ")) << n;
    EXPECT_TRUE(RefusedWith(restore(file_.substr(0, n)), "the preamble and header need")) << n;
  }
  for (size_t n : {static_cast<size_t>(24 + h_size + 1), file_.size() / 2, file_.size() - 1}) {
    EXPECT_TRUE(RefusedWith(restore(file_.substr(0, n)), "truncated: ")) << n;
    EXPECT_TRUE(RefusedWith(restore(file_.substr(0, n)), "its header announces")) << n;
  }
  EXPECT_TRUE(RefusedWith(restore(file_ + "x"), "1 bytes past the end"));
  EXPECT_TRUE(RefusedWith(restore(file_ + file_), "past the end"));
  EXPECT_TRUE(restore(file_).ok());
}

TEST_F(CheckpointFileTest, ForgedButIntactFilesAreRefusedNamingTheField) {
  // The forge itself keeps a good file good.
  EXPECT_TRUE(restore(forge([](auto*, auto*) {})).ok());
  EXPECT_TRUE(RefusedWith(restore(forge([](auto*, auto* s) {
                            uint32_t* id = reinterpret_cast<uint32_t*>((*s)["id"].data());
                            id[1] = id[0];
                          })),
                          "id: not a permutation"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto*, auto* s) {
                            double nan = std::numeric_limits<double>::quiet_NaN();
                            std::memcpy((*s)["velocity"].data() + 8, &nan, 8);
                          })),
                          "velocity: entry 0 is not finite"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto*, auto* s) {
                            double zero = 0;
                            std::memcpy((*s)["density"].data(), &zero, 8);
                          })),
                          "density: entry 0 is 0"));
  // Found by checkpoint_fuzzer: a finite density whose pressure is not (rho^7 overflows).
  EXPECT_TRUE(RefusedWith(restore(forge([](auto*, auto* s) {
                            double huge = 1e300;
                            std::memcpy((*s)["density"].data(), &huge, 8);
                          })),
                          "density: entry 0, 1e+300, gives the pressure inf"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto*, auto* s) {
                            double far = 1e6;
                            std::memcpy((*s)["position"].data(), &far, 8);
                          })),
                          "position: entry 0 is outside the domain along x: 1e+06"));
  // Among the wall's solid particles (0.7 spacings past the face), short of its outermost layer.
  EXPECT_TRUE(RefusedWith(restore(forge([](auto*, auto* s) {
                            double in_wall = -0.07;
                            std::memcpy((*s)["position"].data(), &in_wall, 8);
                          })),
                          "position: entry 0 is inside a solid (a wall or an obstacle)"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto*, auto* s) { (*s)["position"].resize(32); })),
                          "section \"position\" is 2 x 2 f64, expected"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto*, auto* s) { s->erase("velocity"); })),
                          "section \"velocity\" is missing"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto* h, auto* s) {
                            (*s)["extra"] = std::string(8, '\0');
                            auto* e = h->add_sections();
                            e->set_name("extra");
                            e->set_dtype("f64");
                            e->set_components(1);
                          })),
                          "section \"extra\" does not belong"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto* h, auto*) { h->set_model_crc32(1); })),
                          "so it cannot continue that run"));
  EXPECT_TRUE(RefusedWith(
      restore(forge([](auto* h, auto*) { h->mutable_scene()->set_particle_spacing(0.09); })),
      "so it cannot continue that run"));
  EXPECT_TRUE(RefusedWith(
      restore(forge([](auto* h, auto*) { h->mutable_scene()->set_particle_spacing(-1); })),
      "checkpoint: scene.particle_spacing: must be"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto* h, auto*) { h->set_probe_names(1, "other"); })),
                          "probe_names: [p_wall, other, front, ke]"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto* h, auto*) { h->set_probe_samples_total(1); })),
                          "probe_samples_total: 1, fewer than the 3 samples kept"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto* h, auto*) {
                            h->mutable_diagnostics()->set_dt_reason(static_cast<v1::DtReason>(77));
                          })),
                          "diagnostics.dt_reason: unknown value 77"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto* h, auto*) { h->set_time(-1); })),
                          "time: must be finite and >= 0"));
  EXPECT_TRUE(RefusedWith(restore(forge([](auto* h, auto*) { h->set_diverged(true); })),
                          "diagnosis.check: 0 is not a divergence check"));
}

// --- Limits. ---

TEST(CheckpointLimits, RestoreAndForkCountAgainstMaxSessions) {
  Limits l = roomy_limits();
  l.max_sessions = 2;
  SessionManager m(l, 1);
  auto a = create_or_die(&m, dam_break(0.1));
  const std::string file = a->checkpoint("test");
  ASSERT_TRUE(m.fork(a->name()).ok());
  EXPECT_EQ(m.restore(file).status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(absl::StrContains(m.restore(file).status().message(), "max_sessions"));
  EXPECT_EQ(m.fork(a->name()).status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_EQ(m.size(), 2);
}

TEST(CheckpointLimits, AnUploadCountsFromItsHeaderOn) {
  // RestoreSession reserves the session as soon as the header is in, so concurrent uploads
  // count against max_sessions and max_total_bytes before their data has arrived.
  Limits l = roomy_limits();
  l.max_sessions = 1;
  SessionManager m(l, 1);
  std::string file;
  {
    SessionManager other(roomy_limits(), 1);
    file = create_or_die(&other, dam_break(0.1))->checkpoint("test");
  }
  auto header = read_checkpoint_header(file);
  ASSERT_TRUE(header.ok() && *header);
  auto reserved = m.reserve_restore((*header)->header, (*header)->file_bytes, "");
  ASSERT_TRUE(reserved.ok()) << reserved.status();
  const absl::Status busy = m.create(convert::scene_to_proto(dam_break(0.1))).status();
  EXPECT_EQ(busy.code(), absl::StatusCode::kResourceExhausted) << busy;
  EXPECT_TRUE(absl::StrContains(busy.message(), "max_sessions")) << busy;
  EXPECT_EQ(m.reserve_restore((*header)->header, (*header)->file_bytes, "").status().code(),
            absl::StatusCode::kResourceExhausted);
  // The upload completes with its own reservation.
  auto s = m.restore(file, "", *std::move(reserved));
  ASSERT_TRUE(s.ok()) << s.status();
  EXPECT_EQ(m.size(), 1);
  // A header announcing a file over max_session_bytes is refused before the data.
  Limits small = roomy_limits();
  small.max_session_bytes = 1 << 20;
  SessionManager tight(small, 1);
  const absl::Status big = tight.reserve_restore((*header)->header, uint64_t{3} << 20, "").status();
  EXPECT_EQ(big.code(), absl::StatusCode::kResourceExhausted) << big;
  EXPECT_TRUE(absl::StrContains(big.message(), "max_session_bytes: the checkpoint is 3 MiB"))
      << big;
}

TEST(CheckpointLimits, SessionIdsAreCheckedAndUnique) {
  SessionManager m(roomy_limits(), 1);
  auto a = m.create(convert::scene_to_proto(dam_break(0.1)), "run-1.a_b");
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ((*a)->name(), "sessions/run-1.a_b");
  const std::string file = (*a)->checkpoint("test");
  EXPECT_EQ(m.restore(file, "run-1.a_b").status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(m.fork((*a)->name(), "run-1.a_b").status().code(), absl::StatusCode::kAlreadyExists);
  for (const char* bad : {"a/b", "..", "with space", "x\n"}) {
    EXPECT_EQ(m.restore(file, bad).status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  EXPECT_EQ(m.restore(file, std::string(56, 'x')).status().code(),
            absl::StatusCode::kInvalidArgument);
  auto b = m.restore(file, std::string(55, 'x'));
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_TRUE(m.get((*b)->name()).ok());
  EXPECT_EQ(m.size(), 2);
}

TEST(CheckpointLimits, MemoryCapsJudgeTheSceneBeforeItIsBuilt) {
  const Scene scene = dam_break(0.05);
  SessionManager probe(roomy_limits(), 1);
  auto s = create_or_die(&probe, scene);
  const int64_t bytes = s->estimated_bytes();
  ASSERT_GT(bytes, 0);
  // Per session: just under the session's estimate is refused, naming estimate and limit.
  Limits l = roomy_limits();
  l.max_session_bytes = bytes / 2;
  SessionManager tight(l, 1);
  const absl::Status st = tight.create(convert::scene_to_proto(scene)).status();
  EXPECT_EQ(st.code(), absl::StatusCode::kResourceExhausted);
  EXPECT_TRUE(absl::StrContains(st.message(), "max_session_bytes: the scene needs an estimated "))
      << st;
  EXPECT_TRUE(absl::StrContains(st.message(),
                                absl::StrFormat("(%d bytes) per session", l.max_session_bytes)))
      << st;
  EXPECT_EQ(tight.size(), 0);
  // A restore is judged the same (from the checkpoint's scene), and so is a fork's copy.
  const std::string file = s->checkpoint("test");
  EXPECT_TRUE(absl::StrContains(tight.restore(file).status().message(), "max_session_bytes"));
  // Server-wide: two fit, the third does not, whether created, restored or forked.
  Limits t = roomy_limits();
  t.max_total_bytes = bytes * 5 / 2;
  SessionManager total(t, 1);
  auto first = create_or_die(&total, scene);
  ASSERT_TRUE(total.fork(first->name()).ok());
  EXPECT_EQ(total.total_bytes(), 2 * bytes);
  for (const absl::Status& refused :
       {total.create(convert::scene_to_proto(scene)).status(), total.restore(file).status(),
        total.fork(first->name()).status()}) {
    EXPECT_EQ(refused.code(), absl::StatusCode::kResourceExhausted) << refused;
    EXPECT_TRUE(absl::StrContains(refused.message(),
                                  "max_total_bytes: open sessions hold an "
                                  "estimated "))
        << refused;
  }
  ASSERT_TRUE(total.remove(first->name()).ok());
  EXPECT_EQ(total.total_bytes(), bytes);
  EXPECT_TRUE(total.restore(file).ok());
}

TEST(CheckpointLimits, AHugeSceneIsRefusedWithoutBuildingIt) {
  // 8e6 estimated fluid particles would be over 2 GiB; the particle cap is lifted so that the
  // byte cap is what refuses it.
  Scene s = dam_break(0.05);
  s.particle_spacing = 5e-4;
  s.fluid_blocks[0].spacing = 0;
  Limits l = roomy_limits();
  l.max_particles_per_session = int64_t{1} << 40;
  SessionManager m(l, 1);
  const absl::Status st = m.create(convert::scene_to_proto(s)).status();
  EXPECT_EQ(st.code(), absl::StatusCode::kResourceExhausted) << st;
  EXPECT_TRUE(absl::StrContains(st.message(), "max_session_bytes")) << st;
  EXPECT_TRUE(absl::StrContains(st.message(), "GiB")) << st;
}

TEST(MemoryEstimate, TheEstimateBeforeBuildingIsCloseToTheBuiltCount) {
  for (const Scene& scene :
       {dam_break(0.02), with_probes(dam_break(0.05)), taylor_green(), scenes::lecture_demo()}) {
    SceneSize size;
    ASSERT_TRUE(validate_scene(scene, {}, &size).ok());
    auto model = compile_scene(scene);
    ASSERT_TRUE(model.ok());
    const double before = estimate_session_bytes(session_size(scene, size), 1000);
    const double built = std::visit(
        [](const auto& m) { return estimate_session_bytes(session_size(*m), 1000); }, *model);
    EXPECT_NEAR(before / built, 1.0, 0.1) << before << " vs " << built;
  }
}

}  // namespace
}  // namespace sph::service
