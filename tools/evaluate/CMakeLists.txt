# The paper's evaluation (issue 6): builds caches with the precompute library,
# plays them with the player, measures with relume-compare's metrics.
add_executable(relume-evaluate evaluate_main.cpp)
target_link_libraries(relume-evaluate PRIVATE relume::tools relume::player relume::precompute relume::scene fmt::fmt)
relume_set_warnings(relume-evaluate)
