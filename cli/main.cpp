#include <tprobe/version.hpp>
#include <cstdio>
int main() { std::printf("tprobe %s\n", tprobe::tool_version()); }
