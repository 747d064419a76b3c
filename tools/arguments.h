// Shared command-line parsing for the subcommands.
#pragma once

#include <boost/program_options.hpp>
#include <string>
#include <utility>
#include <vector>

#include "core/error.h"

namespace nlcs::cli {

// Runs `check`, which validates only values the command line gave (an
// options struct's Validate(), a library check of a flag's value), and
// reports a value it rejects as a bad command line: UsageError, exit 2.
template <typename Check>
void CheckFlags(Check&& check) {
  try {
    std::forward<Check>(check)();
  } catch (const InvalidArgument& e) {
    throw UsageError(e.what());
  }
}

// Parses `args` against `options` plus one positional argument (named
// `positional_name` in messages) stored in `*positional`. Prints the help and
// returns false when --help was given; throws boost::program_options::error on
// a bad command line.
bool ParseArguments(const std::vector<std::string>& args,
                    const boost::program_options::options_description& options,
                    const char* positional_name, std::string* positional,
                    boost::program_options::variables_map* vm);

// The same with up to `max_positionals` positional arguments, in order, into
// `*positionals` (the caller checks how many it got and says what is missing).
bool ParseArguments(const std::vector<std::string>& args,
                    const boost::program_options::options_description& options,
                    int max_positionals, std::vector<std::string>* positionals,
                    boost::program_options::variables_map* vm);

}  // namespace nlcs::cli
