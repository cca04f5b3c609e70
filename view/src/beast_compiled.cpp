// Boost.Asio's and Boost.Beast's own non-template code, compiled once here
// (their "separate compilation": every file that includes them sees
// BOOST_ASIO_SEPARATE_COMPILATION and BOOST_BEAST_SEPARATE_COMPILATION through
// the relume_beast target, view/CMakeLists.txt) instead of inline in each of
// them: 10 s less of compile time per file at -O3.
#include <boost/asio/impl/src.hpp>
#include <boost/beast/src.hpp>
