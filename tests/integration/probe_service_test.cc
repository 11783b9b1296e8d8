// Probes through the real sphd: samples at step 0 and at every probe_every_steps steps, also
// inside one long StepSession or stream; GetProbes paging and its errors; the newest sample in
// StepSession replies and GetFrame; the samples since the previous frame in each streamed frame;
// the kept-samples limit; reset.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "client/frame_decoder.h"
#include "server/scenes/example_scenes.h"
#include "server/convert/convert.h"
#include "tests/integration/sphd_process.h"

namespace sph {
namespace {

using testing::SphdProcess;

constexpr int kKineticEnergy = 3;  // index of the kinetic-energy probe in probed_scene()

v1::Scene probed_scene(int64_t every) {
  Scene s = scenes::dam_break_2d({.spacing = 0.05});
  s.probes.push_back({"front", FrontProbe{{1, 0, 0}}});
  s.probes.push_back({"height", WaterHeightProbe{{0.1, 1, 0}}});
  s.probes.push_back({"p_wall", PressureProbe{{0.05, 0.1, 0}}});
  s.probes.push_back({"ke", KineticEnergyProbe{}});
  s.probe_every_steps = every;
  return convert::scene_to_proto(s);
}

std::string create(v1::SimulationService::Stub* stub, const v1::Scene& scene,
                   v1::Session* out = nullptr) {
  grpc::ClientContext ctx;
  v1::CreateSessionRequest req;
  *req.mutable_scene() = scene;
  v1::CreateSessionResponse resp;
  grpc::Status st = stub->CreateSession(&ctx, req, &resp);
  EXPECT_TRUE(st.ok()) << st.error_message();
  if (out) *out = resp.session();
  return resp.session().name();
}

v1::StepSessionResponse step(v1::SimulationService::Stub* stub, const std::string& name,
                             int64_t steps) {
  grpc::ClientContext ctx;
  v1::StepSessionRequest req;
  req.set_name(name);
  req.set_steps(steps);
  v1::StepSessionResponse resp;
  grpc::Status st = stub->StepSession(&ctx, req, &resp);
  EXPECT_TRUE(st.ok()) << st.error_message();
  return resp;
}

grpc::Status get_probes(v1::SimulationService::Stub* stub, const std::string& name, int64_t since,
                        int64_t max, v1::GetProbesResponse* resp) {
  grpc::ClientContext ctx;
  v1::GetProbesRequest req;
  req.set_name(name);
  req.set_since_sample(since);
  req.set_max_samples(max);
  return stub->GetProbes(&ctx, req, resp);
}

std::vector<int64_t> steps_of(const v1::ProbeSamples& p) {
  return std::vector<int64_t>(p.steps().begin(), p.steps().end());
}

TEST(Probes, SamplesAtStepZeroAndEveryNSteps) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  v1::Session session;
  const std::string name = create(stub.get(), probed_scene(3), &session);
  const auto& terms = session.facts().active_terms();
  EXPECT_NE(std::find(terms.begin(), terms.end(), "probes"), terms.end());

  v1::GetProbesResponse r;
  ASSERT_TRUE(get_probes(stub.get(), name, 0, 0, &r).ok());
  EXPECT_EQ(std::vector<std::string>(r.samples().names().begin(), r.samples().names().end()),
            (std::vector<std::string>{"front", "height", "p_wall", "ke"}));
  EXPECT_EQ(steps_of(r.samples()), std::vector<int64_t>{0});
  EXPECT_EQ(r.samples().times(0), 0);
  ASSERT_EQ(r.samples().values_size(), 4);
  EXPECT_NEAR(r.samples().values(0), 1.0, 0.05) << "front: the column's last particle row";
  EXPECT_NEAR(r.samples().values(1), 2.0, 0.025) << "height: the column top";
  EXPECT_GT(r.samples().values(2), 0) << "pressure near the bottom";
  EXPECT_EQ(r.next_sample(), 1);

  // One call of 10 steps: samples at 3, 6, 9; the reply carries the newest.
  v1::StepSessionResponse s = step(stub.get(), name, 10);
  EXPECT_EQ(steps_of(s.probes()), std::vector<int64_t>{9});
  EXPECT_EQ(s.probes().first_sample(), 3);
  EXPECT_EQ(s.probes().names_size(), 4);
  s = step(stub.get(), name, 2);  // to step 12, a sample step: equals the reply's diagnostics
  EXPECT_EQ(steps_of(s.probes()), std::vector<int64_t>{12});
  EXPECT_EQ(s.probes().values(kKineticEnergy), s.diagnostics().kinetic_energy());
  EXPECT_EQ(s.probes().times(0), s.diagnostics().time());

  ASSERT_TRUE(get_probes(stub.get(), name, 0, 0, &r).ok());
  EXPECT_EQ(steps_of(r.samples()), (std::vector<int64_t>{0, 3, 6, 9, 12}));
  EXPECT_EQ(r.samples().values_size(), 5 * 4);
  EXPECT_EQ(r.samples().samples_dropped(), 0);
  for (int i = 1; i < r.samples().times_size(); ++i) {
    EXPECT_GT(r.samples().times(i), r.samples().times(i - 1));
  }
  EXPECT_EQ(r.next_sample(), 5);

  // Paging with next_sample.
  std::vector<int64_t> paged;
  int64_t since = 0;
  for (int call = 0; call < 10; ++call) {
    ASSERT_TRUE(get_probes(stub.get(), name, since, 2, &r).ok());
    EXPECT_EQ(r.samples().first_sample(), since);
    EXPECT_LE(r.samples().steps_size(), 2);
    EXPECT_EQ(r.samples().values_size(), 4 * r.samples().steps_size());
    for (int64_t st : r.samples().steps()) paged.push_back(st);
    if (r.next_sample() == since) break;
    since = r.next_sample();
  }
  EXPECT_EQ(paged, (std::vector<int64_t>{0, 3, 6, 9, 12}));
  ASSERT_TRUE(get_probes(stub.get(), name, 100, 0, &r).ok());
  EXPECT_EQ(r.samples().steps_size(), 0);
  EXPECT_EQ(r.next_sample(), 100);

  // GetFrame carries the newest sample.
  {
    grpc::ClientContext ctx;
    v1::GetFrameRequest req;
    req.set_name(name);
    auto reader = stub->GetFrame(&ctx, req);
    v1::GetFrameResponse msg;
    ASSERT_TRUE(reader->Read(&msg));
    EXPECT_EQ(steps_of(msg.chunk().header().probes()), std::vector<int64_t>{12});
    while (reader->Read(&msg)) {
    }
    EXPECT_TRUE(reader->Finish().ok());
  }

  // Reset clears the samples and takes the step-0 one again.
  {
    grpc::ClientContext ctx;
    v1::ResetSessionRequest req;
    req.set_name(name);
    v1::ResetSessionResponse resp;
    ASSERT_TRUE(stub->ResetSession(&ctx, req, &resp).ok());
  }
  ASSERT_TRUE(get_probes(stub.get(), name, 0, 0, &r).ok());
  EXPECT_EQ(steps_of(r.samples()), std::vector<int64_t>{0});
  EXPECT_EQ(r.samples().samples_dropped(), 0);
  EXPECT_EQ(r.next_sample(), 1);
}

TEST(Probes, StreamedFramesCarryTheSamplesSinceThePreviousFrame) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  const std::string name = create(stub.get(), probed_scene(2));
  grpc::ClientContext ctx;
  v1::StreamFramesRequest req;
  req.set_name(name);
  req.set_every_steps(4);
  req.set_max_frames(4);
  auto reader = stub->StreamFrames(&ctx, req);
  client::FrameAssembler assembler;
  std::vector<std::vector<int64_t>> per_frame;
  std::vector<int64_t> frame_steps;
  v1::StreamFramesResponse msg;
  while (reader->Read(&msg)) {
    if (!msg.has_chunk()) continue;
    auto f = assembler.add(msg.chunk());
    ASSERT_TRUE(f.ok()) << f.status();
    if (!*f) continue;
    per_frame.push_back(steps_of((*f)->header.probes()));
    frame_steps.push_back((*f)->header.step());
    EXPECT_EQ((*f)->header.probes().names_size(), 4);
  }
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_EQ(frame_steps, (std::vector<int64_t>{0, 4, 8, 12}));
  EXPECT_EQ(per_frame, (std::vector<std::vector<int64_t>>{{0}, {2, 4}, {6, 8}, {10, 12}}));
}

TEST(Probes, KeepsTheNewestSamplesAndCountsTheDropped) {
  SphdProcess sphd({"--max_probe_samples", "5"});
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  {
    grpc::ClientContext ctx;
    v1::GetServerInfoResponse info;
    ASSERT_TRUE(stub->GetServerInfo(&ctx, v1::GetServerInfoRequest(), &info).ok());
    EXPECT_EQ(info.limits().max_probe_samples(), 5);
  }
  const std::string name = create(stub.get(), probed_scene(1));
  step(stub.get(), name, 20);
  v1::GetProbesResponse r;
  ASSERT_TRUE(get_probes(stub.get(), name, 0, 0, &r).ok());
  EXPECT_EQ(r.samples().first_sample(), 16);
  EXPECT_EQ(r.samples().samples_dropped(), 16);
  EXPECT_EQ(steps_of(r.samples()), (std::vector<int64_t>{16, 17, 18, 19, 20}));
  EXPECT_EQ(r.next_sample(), 21);
}

TEST(Probes, ErrorsAndScenesWithoutProbes) {
  SphdProcess sphd;
  ASSERT_TRUE(sphd.started()) << sphd.log();
  auto stub = sphd.stub();
  v1::GetProbesResponse r;
  EXPECT_EQ(get_probes(stub.get(), "sessions/nosuch", 0, 0, &r).error_code(),
            grpc::StatusCode::NOT_FOUND);
  const std::string name = create(stub.get(), probed_scene(1));
  grpc::Status st = get_probes(stub.get(), name, -1, 0, &r);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("since_sample"), std::string::npos) << st.error_message();
  EXPECT_EQ(get_probes(stub.get(), name, 0, -5, &r).error_code(),
            grpc::StatusCode::INVALID_ARGUMENT);

  // A bad probe is refused naming the field.
  v1::Scene bad = probed_scene(1);
  bad.mutable_probes(2)->set_name("has space");
  {
    grpc::ClientContext ctx;
    v1::CreateSessionRequest req;
    *req.mutable_scene() = bad;
    v1::CreateSessionResponse resp;
    st = stub->CreateSession(&ctx, req, &resp);
    EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
    EXPECT_EQ(st.error_message().rfind("probes[2].name:", 0), 0u) << st.error_message();
  }

  // Without probes: nothing recorded, nothing in the replies.
  v1::Session plain_session;
  const std::string plain = create(
      stub.get(), convert::scene_to_proto(scenes::dam_break_2d({.spacing = 0.05})), &plain_session);
  v1::Session probed_session;
  create(stub.get(), probed_scene(1), &probed_session);
  EXPECT_GT(probed_session.facts().estimated_bytes(), plain_session.facts().estimated_bytes())
      << "the probe log is counted";
  v1::StepSessionResponse s = step(stub.get(), plain, 3);
  EXPECT_FALSE(s.has_probes());
  ASSERT_TRUE(get_probes(stub.get(), plain, 0, 0, &r).ok());
  EXPECT_EQ(r.samples().names_size(), 0);
  EXPECT_EQ(r.samples().steps_size(), 0);
}

}  // namespace
}  // namespace sph
