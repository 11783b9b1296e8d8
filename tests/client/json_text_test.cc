// client/json_text: where a text breaks JSON's grammar, and int64 fields written as numbers.
#include "client/json_text.h"

#include <gtest/gtest.h>

#include "sph/v1/simulation_service.pb.h"

namespace sph::client {
namespace {

TEST(JsonSyntax, ValidJsonHasNoError) {
  EXPECT_FALSE(find_json_syntax_error(R"({"a": [1, -2.5e3, true, null, "x\n\u00e9"], "b": {}})"));
  EXPECT_FALSE(find_json_syntax_error(" [] \n"));
}

TEST(JsonSyntax, TheErrorHasLineAndColumn) {
  const auto e = find_json_syntax_error("{\n  \"a\": 1,\n  \"b\" 2\n}");
  ASSERT_TRUE(e);
  EXPECT_EQ(e->line, 3);
  EXPECT_EQ(e->column, 7);
  EXPECT_EQ(e->what, "expected ':' after the member name");
  const auto open = find_json_syntax_error("{\"a\": \"never closed");
  ASSERT_TRUE(open);
  EXPECT_EQ(open->column, 7);                                     // the string's opening quote
  EXPECT_TRUE(find_json_syntax_error("{\"a\": 1,}"));             // a trailing comma
  EXPECT_TRUE(find_json_syntax_error("[01]"));                    // a leading zero
  EXPECT_TRUE(find_json_syntax_error("{} {}"));                   // two values
  EXPECT_TRUE(find_json_syntax_error(""));                        // none
  EXPECT_TRUE(find_json_syntax_error(std::string(100000, '[')));  // deep, no crash
}

TEST(JsonInt64, Int64FieldsBecomeNumbersAndNothingElseChanges) {
  // Session.facts.num_fluid (int64), diagnostics.step (int64); name is a string of digits.
  const std::string in =
      R"({"name":"123","facts":{"dimension":2,"num_fluid":"5000","active_terms":["7"]},)"
      R"("diagnostics":{"step":"-3","time":0.5,"dt_reason":"DT_REASON_FIXED"},)"
      R"("create_time":"2024-01-01T00:00:00Z","parent_step":"0"})";
  EXPECT_EQ(int64_fields_as_numbers(in, v1::Session::descriptor()),
            R"({"name":"123","facts":{"dimension":2,"num_fluid":5000,"active_terms":["7"]},)"
            R"("diagnostics":{"step":-3,"time":0.5,"dt_reason":"DT_REASON_FIXED"},)"
            R"("create_time":"2024-01-01T00:00:00Z","parent_step":0})");
  // Repeated int64 (ProbeSamples.steps) and messages in a repeated field (ListSessionsResponse).
  EXPECT_EQ(int64_fields_as_numbers(R"({"steps":["0","10"],"names":["1"]})",
                                    v1::ProbeSamples::descriptor()),
            R"({"steps":[0,10],"names":["1"]})");
  EXPECT_EQ(int64_fields_as_numbers(R"({"sessions":[{"parent_step":"4"}]})",
                                    v1::ListSessionsResponse::descriptor()),
            R"({"sessions":[{"parent_step":4}]})");
  EXPECT_EQ(int64_fields_as_numbers("not json", v1::Session::descriptor()), "not json");
}

}  // namespace
}  // namespace sph::client
