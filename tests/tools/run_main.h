// Runs a program's main function in-process, capturing what it prints on stdout.
#pragma once

#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

namespace relume::test {

// `args` without the program name; returns (exit code, stdout).
template <typename Main>
std::pair<int, std::string> runMain(Main&& main, const char* program,
                                    std::vector<std::string> args) {
    args.insert(args.begin(), program);
    std::vector<const char*> argv;
    for (const auto& a : args) argv.push_back(a.c_str());
    testing::internal::CaptureStdout();
    const int rc = main(static_cast<int>(argv.size()), argv.data());
    std::fflush(stdout);
    return {rc, testing::internal::GetCapturedStdout()};
}

}  // namespace relume::test
