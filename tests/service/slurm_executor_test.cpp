// The Slurm executor against stand-in sbatch, squeue and scancel scripts that record their
// calls (the real cluster is tests/slurm/slurm_integration_test.sh).
#include "slurm/slurm_executor.h"

#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <mutex>
#include <random>
#include <thread>

#include <gtest/gtest.h>

#include "slurm/command.h"

namespace crush::slurm {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

SlurmOptions options_in(const fs::path& dir) {
  SlurmOptions o;
  o.partition = "debug";
  o.account = "granular";
  o.time_limit = "00:30:00";
  o.cpus_per_task = 2;
  o.max_parallel = 1;
  o.jobs_per_task = 2;
  o.idle_exit = 3;
  o.server_address = "login1:50051";
  o.token_file = "/etc/crush/token";
  o.crushd_path = "/usr/bin/crushd";
  o.work_dir = (dir / "work").string();
  o.slurm_bin_dir = (dir / "bin").string();
  o.poll_interval = 0.05;
  return o;
}

std::string read_file(const fs::path& path) {
  std::ifstream file(path);
  return {std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>()};
}

int lines_in(const fs::path& path) {
  const std::string text = read_file(path);
  return static_cast<int>(std::count(text.begin(), text.end(), '\n'));
}

// sbatch hands out ids 101, 102, ... and marks each live; squeue shows a live array as one
// running and two pending tasks; scancel ends it. Each records its arguments.
class FakeSlurm : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ =
        fs::temp_directory_path() / ("crush-fake-slurm-" + std::to_string(std::random_device{}()));
    fs::create_directories(dir_ / "bin");
    const std::string d = dir_.string();
    write_tool("sbatch",
               "if [ \"$1\" = --version ]; then echo 'slurm 22.05.8'; exit 0; fi\n"
               "echo \"$@\" >> " +
                   d +
                   "/sbatch.calls\n"
                   "n=$(( $(cat " +
                   d +
                   "/next 2>/dev/null || echo 100) + 1 ))\n"
                   "echo $n > " +
                   d + "/next; touch " + d +
                   "/live.$n\n"
                   "echo \"$n;crushlocal\"\n");
    write_tool("squeue", "echo \"$@\" >> " + d +
                             "/squeue.calls\n"
                             "if [ -e " +
                             d +
                             "/live.$3 ]; then echo \"$3_0 RUNNING\"; "
                             "echo \"$3_[1-2%1] PENDING\"; fi\n");
    write_tool("scancel", "echo \"$@\" >> " + d + "/scancel.calls; rm -f " + d + "/live.$1\n");
  }
  void TearDown() override { fs::remove_all(dir_); }

  void write_tool(const std::string& name, const std::string& body) {
    const fs::path path = dir_ / "bin" / name;
    std::ofstream(path) << "#!/bin/bash\n" << body;
    fs::permissions(path, fs::perms::owner_all);
  }

  // Waits (at most 10 s) until `done` holds.
  template <typename Condition>
  bool eventually(Condition done) {
    for (int i = 0; i < 1000; ++i) {
      if (done())
        return true;
      std::this_thread::sleep_for(10ms);
    }
    return done();
  }

  void set_queued(std::map<std::string, int> queued) {
    std::lock_guard lock(mutex_);
    queued_ = std::move(queued);
  }
  SlurmExecutor::QueuedByStudy queued_by_study() {
    return [this] {
      std::lock_guard lock(mutex_);
      return queued_;
    };
  }

  fs::path dir_;
  std::mutex mutex_;
  std::map<std::string, int> queued_;
};

TEST(SlurmBatchScript, RunsOneWorkerPerTaskWithTheFlagsItWasGiven) {
  const std::string script = batch_script(options_in("/shared"), "abc123", 3);
  for (const char* line :
       {"#SBATCH --job-name=crush-abc123\n", "#SBATCH --array=0-2%1\n",
        "#SBATCH --cpus-per-task=2\n", "#SBATCH --time=00:30:00\n", "#SBATCH --partition=debug\n",
        "#SBATCH --account=granular\n", "#SBATCH --output=/shared/work/abc123/task-%A_%a.log\n",
        "exec '/usr/bin/crushd' work --server login1:50051 --study studies/abc123 --max-jobs 2 "
        "--idle-exit 3 --poll-interval 0.5 --token-file '/etc/crush/token'\n"}) {
    EXPECT_NE(script.find(line), std::string::npos) << line << "in:\n" << script;
  }
  SlurmOptions defaults = options_in("/shared");
  defaults.partition.clear();
  defaults.account.clear();
  defaults.max_parallel = 0;
  const std::string plain = batch_script(defaults, "abc123", 1);
  EXPECT_NE(plain.find("#SBATCH --array=0-0\n"), std::string::npos) << plain;
  EXPECT_EQ(plain.find("--partition"), std::string::npos);
  EXPECT_EQ(plain.find("--account"), std::string::npos);
}

TEST(SlurmBatchScript, BadOptionsAreRefusedNamingTheFlag) {
  auto refusal = [](auto change) {
    SlurmOptions o = options_in("/shared");
    change(o);
    Status valid = validate(o);
    return valid ? std::string("accepted") : valid.error().message;
  };
  EXPECT_EQ(refusal([](SlurmOptions&) {}), "accepted");
  EXPECT_NE(
      refusal([](SlurmOptions& o) { o.partition = "debug; rm -rf /"; }).find("--slurm-partition"),
      std::string::npos);
  EXPECT_NE(refusal([](SlurmOptions& o) { o.time_limit = "1 hour"; }).find("--slurm-time"),
            std::string::npos);
  EXPECT_NE(refusal([](SlurmOptions& o) { o.cpus_per_task = 0; }).find("[1, 1024]"),
            std::string::npos);
  EXPECT_NE(refusal([](SlurmOptions& o) { o.jobs_per_task = 0; }).find("--slurm-jobs-per-task"),
            std::string::npos);
  EXPECT_NE(refusal([](SlurmOptions& o) { o.token_file = "it's"; }).find("--token-file"),
            std::string::npos);
}

TEST_F(FakeSlurm, AStudyGetsOneArrayFollowedBySqueueAndScancelledWhenCancelled) {
  set_queued({{"s1", 5}});
  auto executor = SlurmExecutor::start(options_in(dir_), queued_by_study(), nullptr);
  ASSERT_TRUE(executor.ok()) << executor.error().message;
  ASSERT_TRUE(eventually([&] {
    const std::vector<ArrayStatus> arrays = (*executor)->arrays();
    return arrays.size() == 1 && arrays[0].task_states.count("RUNNING") == 1;
  })) << read_file(dir_ / "sbatch.calls");
  const ArrayStatus array = (*executor)->arrays()[0];
  EXPECT_EQ(array.slurm_job, "101");
  EXPECT_EQ(array.study_id, "s1");
  EXPECT_EQ(array.tasks, 3) << "5 jobs, 2 per task";
  EXPECT_EQ(array.task_states.at("PENDING"), 1) << "a pending range counts once";
  EXPECT_NE(read_file(dir_ / "work" / "s1" / "array.sbatch").find("--array=0-2%1"),
            std::string::npos);
  ASSERT_TRUE(eventually([&] { return lines_in(dir_ / "squeue.calls") >= 5; }));
  EXPECT_EQ(lines_in(dir_ / "sbatch.calls"), 1) << "no second array while one is live";

  (*executor)->study_cancelled("s1");
  ASSERT_TRUE(eventually([&] { return read_file(dir_ / "scancel.calls") == "101\n"; }))
      << read_file(dir_ / "scancel.calls");
  ASSERT_TRUE(eventually([&] { return (*executor)->arrays().empty(); }));
  const int polls = lines_in(dir_ / "squeue.calls");
  set_queued({{"s1", 5}, {"s2", 1}});  // s1 still shows queued jobs: not submitted again
  ASSERT_TRUE(eventually([&] { return lines_in(dir_ / "squeue.calls") >= polls + 3; }));
  EXPECT_EQ(lines_in(dir_ / "sbatch.calls"), 2) << read_file(dir_ / "sbatch.calls");
  ASSERT_EQ((*executor)->arrays().size(), 1u);
  EXPECT_EQ((*executor)->arrays()[0].study_id, "s2");
}

// A task that ended without finishing its job (its array left the queue while the job is
// queued again): a new array picks the job up.
TEST_F(FakeSlurm, AStudyWhoseArrayEndedWithJobsStillQueuedGetsANewOne) {
  set_queued({{"s2", 1}});
  auto executor = SlurmExecutor::start(options_in(dir_), queued_by_study(), nullptr);
  ASSERT_TRUE(executor.ok()) << executor.error().message;
  ASSERT_TRUE(eventually([&] { return fs::exists(dir_ / "live.101"); }));
  fs::remove(dir_ / "live.101");  // the task is gone (scancel, node failure)
  ASSERT_TRUE(eventually([&] { return fs::exists(dir_ / "live.102"); }))
      << read_file(dir_ / "sbatch.calls");
  set_queued({});
  fs::remove(dir_ / "live.102");  // it ran the job
  const int submitted = lines_in(dir_ / "sbatch.calls");
  const int polls = lines_in(dir_ / "squeue.calls");
  ASSERT_TRUE(eventually([&] { return lines_in(dir_ / "squeue.calls") >= polls + 1; }));
  std::this_thread::sleep_for(200ms);  // a few polls more: nothing queued, nothing submitted
  EXPECT_EQ(lines_in(dir_ / "sbatch.calls"), submitted);
}

TEST_F(FakeSlurm, WithoutSbatchTheExecutorDoesNotStartAndSaysWhy) {
  fs::remove(dir_ / "bin" / "sbatch");
  auto executor = SlurmExecutor::start(options_in(dir_), queued_by_study(), nullptr);
  ASSERT_FALSE(executor.ok());
  EXPECT_NE(executor.error().message.find("sbatch"), std::string::npos) << executor.error().message;
}

TEST(RunCommand, ReturnsTheOutputAndExitCodeAndKillsACommandPastItsTimeout) {
  Result<CommandOutput> echoed = run_command({"sh", "-c", "echo out; echo err >&2; exit 3"}, 10);
  ASSERT_TRUE(echoed.ok()) << echoed.error().message;
  EXPECT_EQ(echoed->out, "out\n");
  EXPECT_EQ(echoed->err, "err\n");
  EXPECT_EQ(echoed->exit_code, 3);
  Result<CommandOutput> slow = run_command({"sleep", "30"}, 0.2);
  ASSERT_FALSE(slow.ok());
  EXPECT_NE(slow.error().message.find("no answer within"), std::string::npos);
  EXPECT_EQ(run_command({"/nonexistent/tool"}, 5).error().code, ErrorCode::kNotFound);
}

}  // namespace
}  // namespace crush::slurm
