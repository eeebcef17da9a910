// Placeholder so the acquisition library has a translation unit until its sources land; delete it then.
namespace gonio::detail {
int acquisition_placeholder() { return 0; }
}  // namespace gonio::detail
