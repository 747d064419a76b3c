// Subcommands of the `nlcs` CLI. Each takes the arguments after its name and
// returns the process exit code; errors propagate as exceptions to main().
#pragma once

#include <string>
#include <vector>

namespace nlcs::cli {

// Exit codes shared by every subcommand.
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;  // bad input (scene, file, value, hardware) or a bug
inline constexpr int kExitUsage = 2;    // bad command line (UsageError) only

int RunChannels(const std::vector<std::string>& args);
int RunDesign(const std::vector<std::string>& args);
int RunSimulate(const std::vector<std::string>& args);
int RunInfo(const std::vector<std::string>& args);
int RunRetrieve(const std::vector<std::string>& args);
int RunRun(const std::vector<std::string>& args);
int RunReport(const std::vector<std::string>& args);
int RunAcquire(const std::vector<std::string>& args);
int RunImat(const std::vector<std::string>& args);
int RunCalibrate(const std::vector<std::string>& args);
int RunLoop(const std::vector<std::string>& args);
int RunSweep(const std::vector<std::string>& args);
int RunBound(const std::vector<std::string>& args);

}  // namespace nlcs::cli
