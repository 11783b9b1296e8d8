// Starts the real sphd binary on a loopback port (for integration tests and benchmarks), and
// stops it.
#pragma once

#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "grpcpp/grpcpp.h"
#include "sph/v1/simulation_service.grpc.pb.h"

namespace sph::testing {

class SphdProcess {
 public:
  // Launches `SPHD_BINARY --listen 127.0.0.1:0 --port_file ... extra_args` and waits until it
  // has written its port (at most 20 s).
  explicit SphdProcess(std::vector<std::string> extra_args = {},
                       std::vector<std::string> env = {}) {
    dir_ = std::filesystem::temp_directory_path() /
           ("sphd-test-" + std::to_string(::getpid()) + "-" + std::to_string(counter()++));
    std::filesystem::create_directories(dir_);
    const std::string port_file = (dir_ / "port").string();
    const std::string log_file = (dir_ / "sphd.log").string();
    std::vector<std::string> args = {SPHD_BINARY, "--listen",    "127.0.0.1:0", "--port_file",
                                     port_file,   "--log_level", "info"};
    for (auto& a : extra_args) args.push_back(a);
    pid_ = ::fork();
    if (pid_ == 0) {
      FILE* log = std::fopen(log_file.c_str(), "w");
      if (log) {
        ::dup2(fileno(log), 1);
        ::dup2(fileno(log), 2);
      }
      for (const auto& e : env) ::putenv(const_cast<char*>(e.c_str()));
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(argv[0], argv.data());
      std::_Exit(127);
    }
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (std::chrono::steady_clock::now() < give_up) {
      std::ifstream pf(port_file);
      if (pf >> port_ && port_ > 0) break;
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {  // it exited without listening
        pid_ = -1;
        exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }

  ~SphdProcess() {
    stop();
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }

  bool started() const { return port_ > 0 && pid_ > 0; }
  int port() const { return port_; }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }
  pid_t pid() const { return pid_; }
  std::string log() const {
    std::ifstream f(dir_ / "sphd.log");
    return std::string(std::istreambuf_iterator<char>(f), {});
  }

  std::shared_ptr<grpc::Channel> channel() const {
    return grpc::CreateChannel(address(), grpc::InsecureChannelCredentials());
  }
  std::unique_ptr<v1::SimulationService::Stub> stub() const {
    return v1::SimulationService::NewStub(channel());
  }

  // Sends `sig` and waits for the exit (at most `timeout`); returns the exit status (128 + the
  // signal for one that killed it), or -1 if it had to be killed. For a process that already
  // exited, its exit status.
  int stop(int sig = SIGTERM, std::chrono::seconds timeout = std::chrono::seconds(15)) {
    if (pid_ <= 0) return exit_status_;
    ::kill(pid_, sig);
    const auto give_up = std::chrono::steady_clock::now() + timeout;
    int status = 0;
    while (std::chrono::steady_clock::now() < give_up) {
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        exit_status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
        return exit_status_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    exit_status_ = -1;
    return -1;
  }

 private:
  static int& counter() {
    static int c = 0;
    return c;
  }
  std::filesystem::path dir_;
  pid_t pid_ = -1;
  int port_ = 0;
  int exit_status_ = -1;
};

}  // namespace sph::testing
