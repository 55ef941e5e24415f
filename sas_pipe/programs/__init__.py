"""The sensor and motor abstraction programs (sensors/, motors/), their registry, the
abstraction library loader and the step featurizer: featurize runs them over logs, evaluate
and refine online in a rollout. A new program is one module and one registration."""
