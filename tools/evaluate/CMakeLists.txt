# The paper's evaluation: builds caches with the precompute library, plays
# them with the player, measures with relume-compare's metrics
# (evaluation.cpp); evaluate_main.cpp parses the flags.
add_executable(relume-evaluate evaluate_main.cpp evaluation.cpp)
target_link_libraries(relume-evaluate PRIVATE relume::tools relume::player relume::precompute relume::scene fmt::fmt)
relume_set_warnings(relume-evaluate)
