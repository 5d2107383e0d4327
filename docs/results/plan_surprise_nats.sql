-- The surprise of outcomes (docs/planning.md, *The trigger*): the bearing filter's
-- -log p(outcome | history) of each action's outcome, split by whether it is another aspect,
-- in the surprise step's folders without the correction (data/plan-surprise/*-off-*): every
-- outcome before the disturbance (an episode the disturbance never met: all of them), and the
-- first outcome after a nudge or a swap. docs/results/regenerate.sh runs it through
-- python -m analyze sql.
WITH t AS (
    SELECT regexp_extract(t.filename, '/plan-surprise/r[0-9]+-([a-z]+)-', 1) AS kind,
           t.t, t.action, t.aspect_after <> t.aspect_before AS moved, t.belief_surprise AS s,
           e.disturbed_at
    FROM plan_trace t
    JOIN plan_episodes e
      ON regexp_extract(t.filename, '/plan-surprise/([^/]+)/', 1)
         = regexp_extract(e.filename, '/plan-surprise/([^/]+)/', 1)
     AND t.episode = e.episode
    WHERE regexp_matches(t.filename, '/plan-surprise/r[0-9]+-[a-z]+-at[0-9]+-off-')
),
o AS (
    SELECT 'none' AS disturbance, action, moved, s FROM t
    WHERE disturbed_at IS NULL OR t.t <= disturbed_at
    UNION ALL
    SELECT kind, action, moved, s FROM t WHERE t.t = disturbed_at + 1
)
SELECT disturbance AS "before or after", action,
       CASE WHEN moved THEN 'another aspect' ELSE 'the same aspect' END AS outcome,
       count(*) AS outcomes, printf('%.2f', max(s)) AS "max nats",
       count(*) FILTER (s < 3) AS "below 3", count(*) FILTER (s > 5.5) AS "above 5.5"
FROM o
GROUP BY disturbance, action, moved
ORDER BY disturbance <> 'none', disturbance, action, moved DESC
