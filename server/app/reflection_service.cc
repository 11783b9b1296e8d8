#include "server/app/reflection_service.h"

#include <algorithm>
#include <set>
#include <utility>

#include "google/protobuf/descriptor.h"
#include "google/protobuf/descriptor.pb.h"
#include "grpc/reflection/v1/reflection.grpc.pb.h"
#include "grpc/reflection/v1alpha/reflection.grpc.pb.h"
#include "server/engine/check.h"

namespace sph {
namespace {

namespace pb = google::protobuf;

// One implementation for both versions: `Api` is the generated ServerReflection of v1 or
// v1alpha, whose messages have the same fields.
template <class Api, class Request, class Response>
class ReflectionService final : public Api::Service {
 public:
  explicit ReflectionService(std::vector<std::string> services) : services_(std::move(services)) {}

  grpc::Status ServerReflectionInfo(grpc::ServerContext*,
                                    grpc::ServerReaderWriter<Response, Request>* stream) override {
    // The files this stream was sent already; each goes once (as the API allows).
    std::set<std::string> sent;
    Request req;
    while (stream->Read(&req)) {
      Response resp;
      resp.set_valid_host(req.host());
      *resp.mutable_original_request() = req;
      answer(req, &sent, &resp);
      if (!stream->Write(resp)) break;
    }
    return grpc::Status::OK;
  }

 private:
  void answer(const Request& req, std::set<std::string>* sent, Response* resp) const {
    const pb::DescriptorPool* pool = pb::DescriptorPool::generated_pool();
    switch (req.message_request_case()) {
      case Request::kListServices:
        for (const std::string& name : services_) {
          resp->mutable_list_services_response()->add_service()->set_name(name);
        }
        return;
      case Request::kFileByFilename:
        return send_file(pool->FindFileByName(req.file_by_filename()),
                         "no file " + req.file_by_filename(), sent, resp);
      case Request::kFileContainingSymbol:
        return send_file(pool->FindFileContainingSymbol(req.file_containing_symbol()),
                         "no symbol " + req.file_containing_symbol(), sent, resp);
      case Request::kFileContainingExtension: {
        const auto& ext = req.file_containing_extension();
        const pb::Descriptor* type = pool->FindMessageTypeByName(ext.containing_type());
        const pb::FieldDescriptor* field =
            type ? pool->FindExtensionByNumber(type, ext.extension_number()) : nullptr;
        return send_file(field ? field->file() : nullptr,
                         "no extension " + std::to_string(ext.extension_number()) + " of " +
                             ext.containing_type(),
                         sent, resp);
      }
      case Request::kAllExtensionNumbersOfType: {
        const pb::Descriptor* type =
            pool->FindMessageTypeByName(req.all_extension_numbers_of_type());
        if (type == nullptr) {
          return error(grpc::StatusCode::NOT_FOUND,
                       "no type " + req.all_extension_numbers_of_type(), resp);
        }
        std::vector<const pb::FieldDescriptor*> fields;
        pool->FindAllExtensions(type, &fields);
        auto* numbers = resp->mutable_all_extension_numbers_response();
        numbers->set_base_type_name(type->full_name());
        for (const pb::FieldDescriptor* f : fields) numbers->add_extension_number(f->number());
        return;
      }
      default:
        return error(grpc::StatusCode::INVALID_ARGUMENT, "no request in the message", resp);
    }
  }

  // `file` and the files it imports, transitively, less those sent already; NOT_FOUND with
  // `missing` when `file` is null.
  static void send_file(const pb::FileDescriptor* file, const std::string& missing,
                        std::set<std::string>* sent, Response* resp) {
    if (file == nullptr) return error(grpc::StatusCode::NOT_FOUND, missing, resp);
    auto* files = resp->mutable_file_descriptor_response();
    std::vector<const pb::FileDescriptor*> todo = {file};
    while (!todo.empty()) {
      const pb::FileDescriptor* f = todo.back();
      todo.pop_back();
      if (!sent->insert(f->name()).second) continue;
      pb::FileDescriptorProto proto;
      f->CopyTo(&proto);
      proto.SerializeToString(files->add_file_descriptor_proto());
      for (int i = 0; i < f->dependency_count(); ++i) todo.push_back(f->dependency(i));
    }
  }

  static void error(grpc::StatusCode code, const std::string& message, Response* resp) {
    resp->mutable_error_response()->set_error_code(static_cast<int32_t>(code));
    resp->mutable_error_response()->set_error_message(message);
  }

  const std::vector<std::string> services_;
};

namespace rv1 = grpc::reflection::v1;
namespace rv1alpha = grpc::reflection::v1alpha;

}  // namespace

std::vector<std::unique_ptr<grpc::Service>> make_reflection_services(
    std::vector<std::string> services) {
  services.push_back(rv1::ServerReflection::service_full_name());
  services.push_back(rv1alpha::ServerReflection::service_full_name());
  std::sort(services.begin(), services.end());
  // (Naming a message type of each version links its generated descriptor.)
  SPH_CHECK(rv1::ServerReflectionRequest::descriptor() != nullptr &&
            rv1alpha::ServerReflectionRequest::descriptor() != nullptr);
  for (const std::string& name : services) {
    SPH_CHECK(pb::DescriptorPool::generated_pool()->FindServiceByName(name) != nullptr, name,
              ": served, but its descriptor is not linked into sphd");
  }
  std::vector<std::unique_ptr<grpc::Service>> out;
  out.push_back(
      std::make_unique<ReflectionService<rv1::ServerReflection, rv1::ServerReflectionRequest,
                                         rv1::ServerReflectionResponse>>(services));
  out.push_back(std::make_unique<
                ReflectionService<rv1alpha::ServerReflection, rv1alpha::ServerReflectionRequest,
                                  rv1alpha::ServerReflectionResponse>>(services));
  return out;
}

}  // namespace sph
