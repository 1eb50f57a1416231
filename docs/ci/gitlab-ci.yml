# GitLab CI: check a model's derived averaged equations in every pipeline. Copy to
# .gitlab-ci.yml in the repository that keeps your model files next to your paper. verify fails
# the job when a pinned equation or a declared check stops agreeing with the derivation, and
# GitLab shows the JUnit report per check in the merge request.
verify:
  image: rust:latest
  script:
    - cargo build --release -p verify
    - target/release/verify models/*.toml --junit verify.xml
  artifacts:
    when: always
    reports:
      junit: verify.xml
