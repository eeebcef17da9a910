// The ordering options check themselves: neighbours outside [1, 32] is refused naming the field,
// before any ordering is done.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "gonio/acquisition/motion.hpp"
#include "gonio/core/error.hpp"

using namespace gonio::acquisition;

namespace gonio {
namespace {

TEST(OrderOptions, NeighboursOutOfTheirDomainAreRefusedByField) {
  for (int n : {0, -3, 33}) {
    OrderOptions o;
    o.neighbours = n;
    try {
      o.validate();
      ADD_FAILURE() << n << " was taken";
    } catch (const InvalidOption& e) {
      EXPECT_EQ(e.field(), "neighbours");
      EXPECT_EQ(e.detail(), "must be in [1, 32], got " + std::to_string(n));
    }
    // order_for_time checks them even with nothing to order.
    EXPECT_THROW(order_for_time(default_sim_rig(), {}, home_position(), o), InvalidOption);
  }
  for (int n : {1, 8, 32}) {
    OrderOptions o;
    o.neighbours = n;
    EXPECT_NO_THROW(o.validate());
  }
}

}  // namespace
}  // namespace gonio
