// relume-player's program: it plays a cache and, with --online, grows it, so
// it lives in the room that sees both playback and growth.
#pragma once

namespace relume {

// The command-line program relume-player; returns the exit code.
int playerMain(int argc, const char* const* argv);

}  // namespace relume
