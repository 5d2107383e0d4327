-- The turning table of docs/planning.md (*Turning the cube over*): per root seed and goal top=N,
-- the episodes that perceived the goal within the budget and their mean actions (a failure
-- counts the whole budget, 15), for the value planner on the imsl-learned and on the
-- random-learned library and on the lift ground truth (the oracle) and for random actions, from the folders data/plan-turn/rR-ARM-topN;
-- the `all` rows pool the goals, with the Wilson 95 % interval of the success rate.
-- docs/results/regenerate.sh runs it through python -m analyze sql.
WITH e AS (
    SELECT regexp_extract(filename, '/r([0-9]+)-[a-z]+-top[0-9]+/episodes/', 1) AS root,
           regexp_extract(filename, '/r[0-9]+-([a-z]+)-top[0-9]+/episodes/', 1) AS arm,
           goal, success, actions
    FROM plan_episodes
    WHERE regexp_matches(filename, '/plan-turn/r[0-9]+-[a-z]+-top[0-9]+/episodes/')
),
g AS (
    SELECT CASE WHEN grouping(root) = 1 THEN 'both' ELSE root END AS root_label,
           CASE WHEN grouping(goal) = 1 THEN 'all' ELSE goal END AS goal_label,
           grouping(root) AS pooled_roots, grouping(goal) AS pooled_goals, arm,
           count(*) AS n, count(*) FILTER (success) AS k, avg(actions) AS mean_actions
    FROM e
    GROUP BY GROUPING SETS ((root, goal, arm), (root, arm), (arm))
),
w AS (
    SELECT *, k / n AS p, 1.96 AS z FROM g
),
cell AS (
    SELECT root_label, goal_label, pooled_roots, pooled_goals, arm,
           k || '/' || n || ', ' || printf('%.2f', mean_actions)
           || CASE WHEN pooled_goals = 1 THEN printf(' [%.2f, %.2f]',
                  greatest(0, ((p + z * z / (2 * n)) - z * sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / (1 + z * z / n)),
                  least(1, ((p + z * z / (2 * n)) + z * sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / (1 + z * z / n)))
              ELSE '' END AS text
    FROM w
)
SELECT root_label AS "root seed", goal_label AS goal,
       max(text) FILTER (arm = 'imsl') AS "plan, imsl-learned",
       max(text) FILTER (arm = 'random') AS "plan, random-learned",
       max(text) FILTER (arm = 'truth') AS "plan, ground truth",
       max(text) FILTER (arm = 'actions') AS "random actions"
FROM cell
GROUP BY root_label, goal_label, pooled_roots, pooled_goals
ORDER BY pooled_roots, root_label, pooled_goals, goal_label
