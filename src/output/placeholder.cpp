// Placeholder so the output library has a translation unit until its sources land; delete it then.
namespace gonio::detail {
int output_placeholder() { return 0; }
}  // namespace gonio::detail
