"""Cases and independent references shared by several test files (and the benches
that reuse them): small studies for the commands, CRE and reduced-basis cases,
exact solutions of a box, and scikit-fem truths."""
