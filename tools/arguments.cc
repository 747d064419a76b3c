#include "tools/arguments.h"

#include <iostream>

#include "tools/progress.h"

namespace nlcs::cli {
namespace po = boost::program_options;

namespace {

// Parses `options` plus one hidden option `name` taking up to `count`
// positionals; false (after printing the help) for --help.
bool Parse(const std::vector<std::string>& args, const po::options_description& options, const char* name,
           po::value_semantic* positional, int count, po::variables_map* vm) {
  // Options every command has.
  po::options_description common("common options");
  common.add_options()("quiet,q", "show no progress (errors and warnings still print)");
  po::options_description hidden;
  hidden.add_options()(name, positional);
  po::options_description all;
  all.add(options).add(common).add(hidden);
  po::positional_options_description order;
  order.add(name, count);
  po::store(po::command_line_parser(args).options(all).positional(order).run(), *vm);
  if (vm->count("help")) {
    std::cout << options << "\n" << common << "\n";
    return false;
  }
  SetProgressQuiet(vm->count("quiet") > 0);
  po::notify(*vm);
  return true;
}

}  // namespace

bool ParseArguments(const std::vector<std::string>& args, const po::options_description& options,
                    const char* positional_name, std::string* positional, po::variables_map* vm) {
  return Parse(args, options, positional_name, po::value(positional), 1, vm);
}

bool ParseArguments(const std::vector<std::string>& args, const po::options_description& options,
                    int max_positionals, std::vector<std::string>* positionals,
                    po::variables_map* vm) {
  return Parse(args, options, "positionals", po::value(positionals), max_positionals, vm);
}

}  // namespace nlcs::cli
