// Running headless Chromium: a fresh profile directory, no network services, a time limit, and
// stdout / stderr captured to files.
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fcntl.h>

#include <cerrno>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "gonio/core/error.hpp"
#include "gonio/output/plot.hpp"

extern char** environ;

namespace gonio::output {

std::filesystem::path chromium_path() {
  if (const char* env = std::getenv("GONIO_CHROMIUM"); env && *env) {
    if (std::filesystem::exists(env)) return env;
    return {};
  }
  for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser"})
    if (std::filesystem::exists(p)) return p;
  return {};
}

namespace {

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

}  // namespace

int run_chromium(const std::vector<std::string>& args, std::string* out, std::string* err,
                 int timeout_seconds) {
  const std::filesystem::path exe = chromium_path();
  if (exe.empty())
    throw Error("Chromium not found (install Debian's chromium or set GONIO_CHROMIUM)");
  std::string tmpl = (std::filesystem::temp_directory_path() / "gonio-chromium-XXXXXX").string();
  if (!mkdtemp(tmpl.data())) throw Error("cannot create a temporary directory for Chromium");
  const std::filesystem::path dir = tmpl;
  const std::filesystem::path out_file = dir / "stdout.txt", err_file = dir / "stderr.txt";
  std::vector<std::string> argv_s = {"timeout",
                                     "-k",
                                     "5",
                                     std::to_string(timeout_seconds),
                                     exe.string(),
                                     "--headless",
                                     "--no-sandbox",
                                     "--disable-gpu",
                                     "--disable-quic",
                                     "--no-first-run",
                                     "--disable-background-networking",
                                     "--disable-component-update",
                                     "--disable-sync",
                                     "--disable-extensions",
                                     "--user-data-dir=" + (dir / "profile").string()};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&fa, 1, out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  posix_spawn_file_actions_addopen(&fa, 2, err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, "timeout", &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) {
    std::filesystem::remove_all(dir);
    throw Error("cannot start Chromium (" + exe.string() + ")");
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (out) *out = slurp(out_file);
  if (err) *err = slurp(err_file);
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  return 128 + (WIFSIGNALED(status) ? WTERMSIG(status) : 0);
}

void svg_to_png(const std::string& svg, int width, int height, const std::filesystem::path& png) {
  std::string tmpl = (std::filesystem::temp_directory_path() / "gonio-svg-XXXXXX").string();
  if (!mkdtemp(tmpl.data())) throw Error("cannot create a temporary directory");
  const std::filesystem::path dir = tmpl;
  const std::filesystem::path page = dir / "plot.html";
  {
    std::ofstream f(page);
    f << "<!DOCTYPE html><html><head><meta charset=\"utf-8\"><style>html,body{margin:0;"
         "padding:0;background:#fff;overflow:hidden}</style></head><body>"
      << svg << "</body></html>";
  }
  const std::filesystem::path shot = dir / "shot.png";
  std::string out, err;
  const int rc =
      run_chromium({"--hide-scrollbars", "--force-device-scale-factor=1",
                    "--window-size=" + std::to_string(width) + "," + std::to_string(height),
                    "--screenshot=" + shot.string(), "file://" + page.string()},
                   &out, &err);
  std::error_code ec;
  if (rc != 0 || !std::filesystem::exists(shot)) {
    std::filesystem::remove_all(dir, ec);
    throw Error(png.string() + ": Chromium could not render the plot (exit " + std::to_string(rc) +
                ")");
  }
  std::filesystem::copy_file(shot, png, std::filesystem::copy_options::overwrite_existing, ec);
  std::filesystem::remove_all(dir);
  if (ec) throw Error(png.string() + ": cannot write: " + ec.message());
}

}  // namespace gonio::output
