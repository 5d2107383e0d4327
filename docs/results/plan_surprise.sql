-- The surprise table of docs/planning.md (*Surprise and correction*, measured): per root seed and
-- disturbance (a nudge, or a swap for the ARcube-mirror, after action 0 or 1), how many episodes
-- the disturbance met (an episode that reached the goal first is not disturbed) and how many of
-- them reached the goal, without the correction (`--surprise off`) and with it (`cusum`), then
-- every episode and its mean actions (a failure counts the budget, 10); `both` pools the root
-- seeds, also split into the six view goals and the four GRASP goals. Wilson 95 % intervals.
-- From the folders data/plan-surprise/rR-KIND-atK-TRIGGER-GOAL; docs/results/regenerate.sh runs
-- it through python -m analyze sql.
WITH e AS (
    SELECT regexp_extract(filename, '/plan-surprise/r([0-9]+)-', 1) AS root,
           regexp_extract(filename, '/plan-surprise/r[0-9]+-[a-z]+-at[0-9]+-([a-z]+)-[^/]+/episodes/', 1)
               AS trig,
           disturb, success, actions, disturbed_at IS NOT NULL AS disturbed,
           CASE WHEN goal LIKE 'held%' THEN 'grasp' ELSE 'view' END AS kind
    FROM plan_episodes
    WHERE regexp_matches(filename, '/plan-surprise/r[0-9]+-[a-z]+-at[0-9]+-[a-z]+-[^/]+/episodes/')
),
g AS (
    SELECT CASE WHEN grouping(root) = 1 THEN 'both' ELSE root END AS root_label,
           CASE WHEN grouping(kind) = 1 THEN 'all' ELSE kind END AS goals,
           grouping(root) AS pooled, grouping(kind) AS all_goals, disturb, trig,
           count(*) AS n, count(*) FILTER (success) AS k,
           count(*) FILTER (disturbed) AS nd, count(*) FILTER (disturbed AND success) AS kd,
           avg(actions) AS mean_actions
    FROM e
    GROUP BY GROUPING SETS ((root, disturb, trig), (disturb, trig), (kind, disturb, trig))
),
w AS (
    SELECT *, kd / greatest(nd, 1) AS p, 1.96 AS z FROM g
),
cell AS (
    SELECT root_label, goals, pooled, all_goals, disturb, trig, nd,
           kd || '/' || nd || CASE WHEN nd = 0 THEN '' ELSE printf(' [%.2f, %.2f]',
               greatest(0, ((p + z * z / (2 * nd)) - z * sqrt(p * (1 - p) / nd + z * z / (4 * nd * nd))) / (1 + z * z / nd)),
               least(1, ((p + z * z / (2 * nd)) + z * sqrt(p * (1 - p) / nd + z * z / (4 * nd * nd))) / (1 + z * z / nd)))
           END AS reached,
           k || '/' || n || ', ' || printf('%.2f', mean_actions) AS every
    FROM w
)
SELECT root_label AS "root seed", goals, disturb AS disturbance,
       max(nd) FILTER (trig = 'cusum') AS disturbed,
       max(reached) FILTER (trig = 'off') AS "disturbed reached, off",
       max(reached) FILTER (trig = 'cusum') AS "disturbed reached, cusum",
       max(every) FILTER (trig = 'off') AS "all episodes, off",
       max(every) FILTER (trig = 'cusum') AS "all episodes, cusum"
FROM cell
GROUP BY root_label, goals, pooled, all_goals, disturb
ORDER BY pooled, root_label, all_goals DESC, goals, disturb
