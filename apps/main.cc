// The `stride` program: one binary, one subcommand per job (DESIGN.md, "Command line").
// Exit codes: 0 success, 2 bad input, 1 internal failure.

#include <cstdio>
#include <exception>
#include <iostream>

#include "commands.h"
#include "stride/core/error.h"
#include "stride/core/version.h"

int main(int argc, char** argv) {
  CLI::App app{"stride: motion-cost data generation, inference and planning for legged robots",
               "stride"};
  app.set_version_flag("--version", std::string("stride ") + stride::kVersion);
  app.require_subcommand(1);
  app.fallthrough(false);

  stride::app::RegisterTerrainCommand(app);
  stride::app::RegisterMapCommand(app);
  stride::app::RegisterScanCommands(app);
  stride::app::RegisterRolloutCommands(app);
  stride::app::RegisterDatagenCommands(app);
  stride::app::RegisterInferCommands(app);
  stride::app::RegisterEvaluateCommand(app);
  stride::app::RegisterPlanCommand(app);
  stride::app::RegisterNavigateCommand(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    // --help and --version arrive here too, with exit code 0.
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  } catch (const stride::InputError& e) {
    std::cerr << "stride: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "stride: internal error: " << e.what() << "\n";
    return 1;
  } catch (...) {
    std::cerr << "stride: internal error: unknown exception\n";
    return 1;
  }
  return 0;
}
