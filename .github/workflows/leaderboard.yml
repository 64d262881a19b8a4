# The leaderboard, built by CI.
#
# Pull requests that touch leaderboard/: refuse any change to leaderboard/results/ (only the
# board's build writes it; its MANIFEST.json vouches for the lifetimes), validate the changed
# submissions and score them (unchanged entries come from the committed results through the cache), then
# upload the preview board as an artifact. The submitted code runs on the `pull_request`
# event (never `pull_request_target`): no secrets and a read-only token.
#
# Pushes to main: rebuild the board and commit the generated files. Only this job gets a
# token that can write, and it runs code that was reviewed and merged. A commit pushed with
# GITHUB_TOKEN does not start another workflow run, so this cannot loop.
name: leaderboard
on:
  pull_request:
    paths:
      - "leaderboard/submissions/**"
      - "leaderboard/agents/**"
      - "leaderboard/results/**"
  push:
    branches: [main]
    paths:
      - "leaderboard/submissions/**"
      - "leaderboard/agents/**"
      - "timegen/**"
      - "envs/**"
      - "baselines/**"
      - "pyproject.toml"
  workflow_dispatch:
permissions:
  contents: read
concurrency:
  group: leaderboard-${{ github.ref }}
  cancel-in-progress: ${{ github.event_name == 'pull_request' }}
jobs:
  score-pull-request:
    if: github.event_name == 'pull_request'
    runs-on: ubuntu-latest
    timeout-minutes: 120
    permissions:
      contents: read
    steps:
      - uses: actions/checkout@v4
        with:
          fetch-depth: 0
          persist-credentials: false
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install timegen
        run: python -m pip install -e .
      - name: Refuse changes to results/ (only the build writes them)
        env:
          BASE: ${{ github.event.pull_request.base.sha }}
        run: timegen leaderboard validate --root leaderboard --base "$BASE"
      - name: Changed submissions
        id: changed
        env:
          BASE: ${{ github.event.pull_request.base.sha }}
        run: |
          git diff --name-only --diff-filter=AMR "$BASE" HEAD -- 'leaderboard/submissions/*.toml' \
            > changed.txt
          echo "changed submissions:"; cat changed.txt
          echo "count=$(wc -l < changed.txt)" >> "$GITHUB_OUTPUT"
      - name: Validate the changed submissions
        if: steps.changed.outputs.count != '0'
        run: xargs -a changed.txt -d '\n' timegen leaderboard validate --root leaderboard
      - name: Install the submissions' extra requirements
        if: steps.changed.outputs.count != '0'
        run: |
          xargs -a changed.txt -d '\n' timegen leaderboard requirements > requirements.txt
          if [ -s requirements.txt ]; then python -m pip install -r requirements.txt; fi
      - name: Score what changed and build a preview board
        run: timegen leaderboard build --root leaderboard
      - name: Upload the results
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: leaderboard-preview
          path: |
            leaderboard/results/
            leaderboard/results.csv
            leaderboard/README.md
            leaderboard/index.html
            leaderboard/plots/
          if-no-files-found: warn

  rebuild:
    if: github.event_name != 'pull_request'
    runs-on: ubuntu-latest
    timeout-minutes: 240
    permissions:
      contents: write
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
      - name: Install timegen and the submissions' extra requirements
        run: |
          python -m pip install -e .
          timegen leaderboard requirements leaderboard/submissions/*.toml > requirements.txt
          if [ -s requirements.txt ]; then python -m pip install -r requirements.txt; fi
      - name: Rebuild the board (missing or stale entries are scored)
        id: build
        run: timegen leaderboard build --root leaderboard
        continue-on-error: true
      - name: Commit the generated files
        run: |
          git config user.name "github-actions[bot]"
          git config user.email "41898282+github-actions[bot]@users.noreply.github.com"
          git add leaderboard/results leaderboard/results.csv leaderboard/README.md \
            leaderboard/index.html leaderboard/plots
          if git diff --cached --quiet; then
            echo "the board is up to date"
          else
            git commit -m "leaderboard: rebuild for ${GITHUB_SHA::7}"
            git push
          fi
      - name: Fail when a submission had a problem (the board was still built)
        if: steps.build.outcome == 'failure'
        run: |
          echo "::error::timegen leaderboard build reported problems; see the build step's log"
          exit 1
