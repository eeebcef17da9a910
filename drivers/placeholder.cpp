// Placeholder so the drivers library has a translation unit until its sources land; delete it then.
namespace gonio::detail {
int drivers_placeholder() { return 0; }
}  // namespace gonio::detail
