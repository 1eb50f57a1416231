# GitHub Actions: check a model's derived averaged equations on every push and pull request.
# Copy to .github/workflows/verify.yml in the repository that keeps your model files next to
# your paper. verify fails the job when a pinned equation ([verify.expect.averaged], ...) or a
# declared check stops agreeing with the derivation; with GITHUB_ACTIONS=true (set by GitHub)
# each failure is also an annotation on the model file's line, and the JUnit report shows per
# check in the job's test summary.
name: verify
on: [push, pull_request]
jobs:
  verify:
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: dtolnay/rust-toolchain@stable
      - name: Build verify
        run: cargo build --release -p verify
      - name: Verify the models
        run: target/release/verify models/*.toml --junit verify.xml
      - name: Keep the JUnit report
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: verify-junit
          path: verify.xml
